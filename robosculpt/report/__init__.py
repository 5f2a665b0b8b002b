"""The one-command report (a front-end beside :mod:`robosculpt.cli`): task -> IK -> collisions -> figures ->
scene -> ``index.html``. It runs the pipeline (:mod:`robosculpt.ik`, :mod:`robosculpt.analysis`) and draws
the results with :mod:`robosculpt.view`.

* :mod:`~robosculpt.report.write`: :func:`write_report`, the folder written whole or not at all, and its
  :class:`Report`;
* :mod:`~robosculpt.report.page`: the folder's ``index.html``.
"""

from .write import Report, Stage, write_report

__all__ = ["Report", "Stage", "write_report"]
