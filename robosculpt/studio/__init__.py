"""The live redesign studio (a front-end beside :mod:`robosculpt.cli`): a viser page where the design,
the placement and the run meet. It runs the pipeline (:mod:`robosculpt.ik`, :mod:`robosculpt.analysis`)
and draws with :mod:`robosculpt.view` (the shared scene description of :mod:`robosculpt.view.scene_items`).

* :mod:`~robosculpt.studio.app`: :class:`Studio`, the page's state and callbacks;
* :mod:`~robosculpt.studio.scene`: the viser renderer of the scene description, the placement gizmo;
* :mod:`~robosculpt.studio.design`, :mod:`~robosculpt.studio.design_panel`: the DH table being edited, its panel;
* :mod:`~robosculpt.studio.run`, :mod:`~robosculpt.studio.run_panel`, :mod:`~robosculpt.studio.plots`: the
  background run, its panel and charts;
* :mod:`~robosculpt.studio.server`, :mod:`~robosculpt.studio.io`: viser on 127.0.0.1 only, the saves' folder.

Each name is imported on first use (:mod:`robosculpt._lazy`): the CLI builds its parser without viser.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .app import Studio
    from .design import Design, DesignState
    from .run import RunRequest, StudioRun
    from .server import StudioServer

#: Each name and the module that defines it, imported on first use.
_EXPORTS = {
    "Studio": ".app",
    "Design": ".design",
    "DesignState": ".design",
    "RunRequest": ".run",
    "StudioRun": ".run",
    "StudioServer": ".server",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
