"""One verdict over every safety check of a run: ``safe``, ``unsafe`` (which margin, how much, when) or ``stopped``.

The checks: the arm's distances to the head, the table and itself along the run
(:class:`~robosculpt.analysis.collisions.CollisionReport`, above the patient's margin), and the
task's clearances over the part of the path the run reached: the critical structures (burr and
shaft surfaces beyond their margins, mesh tasks), the shaft's clearance from the bone (mesh tasks)
and the tool axis's clearance from the rim of the opening (d_cl of (4.15)). A check that could
not run is listed with the reason, never counted as passed: a verdict with the patient unchecked
is ``incomplete``, not ``safe``.

A mesh task's run is also judged by what it cuts, once its cut was simulated (``robosculpt simulate``,
``report``: a ``cut`` file's arrays): the overcut into the wall against a tolerance (an upper bound), the
shaft never cutting bone, and the removed bone's distance to each critical structure against its margin.
Without a simulated cut these are listed as not run (never passed by omission); a cone task has no cut model.

A task placed by ``[registration]`` is also judged by the registration error: the Monte Carlo probability
that the achieved burr path keeps each critical structure's margin (as given) when the image is re-registered
under fiducial noise (:func:`~robosculpt.analysis.registration.run_registration_check`). The verdict names the
weakest structure and its probability; the check fails (``unsafe``) when that probability lies below the
margins' stated confidence by more than :data:`PROBABILITY_SIGMAS` standard errors (the planner inflated the
margins for that confidence, so a lower sampled probability means the inflation did not cover the error).
A run with fiducials whose check did not run is ``incomplete`` ("registration check not run"), never ``safe``.
"""

from .check import STATUSES, Check, Verdict
from .checks import NO_REGISTRATION_CHECK, OVERCUT_TOLERANCE, PROBABILITY_SIGMAS, cut_checks, registration_checks
from .judge import judge, judge_cut

__all__ = [
    "Check",
    "Verdict",
    "judge",
    "judge_cut",
    "cut_checks",
    "registration_checks",
    "STATUSES",
    "OVERCUT_TOLERANCE",
    "PROBABILITY_SIGMAS",
    "NO_REGISTRATION_CHECK",
]
