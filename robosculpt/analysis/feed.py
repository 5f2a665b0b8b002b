"""The adaptive feed of a mesh task (issue 23, item 7): the cut simulation's engagement along the fixed feed's path
times the task again under ``[tool] max_engagement``.

The burr's engagement (m^3/s) at each sample of the fixed feed's desired path is turned into the area A(s) it meets
per metre of path (:func:`robosculpt.task.mesh.timing.engagement_profile`), and the task is timed again with the feed
capped at Q / A within ``feed_rate`` and ``accel_limit`` (:func:`robosculpt.task.mesh.timing.time_path`). The desired
path stands for the achieved one (the IK tracks it to well under the simulation's voxel), and the burr is a ball,
so the tool axis does not enter: A(s) holds for the adapted timing too. The layering keeps the simulation out of
``robosculpt.task``: the front-ends (``robosculpt task``, ``ik``, ``report``) adapt the spec they load.
"""

from __future__ import annotations

import numpy as np

from ..task.mesh.feed_report import FeedReport, feed_report
from ..task.mesh.spec import MeshTaskSpec
from ..task.mesh.timing import engagement_profile
from .cut.scene import CutScene
from .cut.simulate import simulate_cut

__all__ = ["FeedReport", "adapt_feed", "engagement_of", "feed_report", "FEED_VOXEL"]

#: Column pitch (m) of the simulation that measures the engagement: a tenth of a millimetre resolves the engaged
#: area of a millimetre burr to about a percent, at a sixteenth of the columns of the report's 0.05 mm.
FEED_VOXEL = 1e-4


def engagement_of(spec: MeshTaskSpec, *, voxel: float = FEED_VOXEL) -> tuple[np.ndarray, np.ndarray]:
    """(t, engagement): the simulated removal rate (m^3/s) at each sample of ``spec``'s desired path."""
    task = spec.sample(check=False)
    scene = CutScene.from_arrays(task.extras)
    cut = simulate_cut(scene, task.t, task.p, task.R[:, :, 2], voxel=voxel)
    return task.t, cut.engagement


def adapt_feed(spec: MeshTaskSpec, *, voxel: float = FEED_VOXEL) -> MeshTaskSpec:
    """``spec`` timed by the adaptive feed of its ``[tool] max_engagement`` (module docstring).

    Raises:
        InvalidInput: the tool has no ``max_engagement``.
    """
    from ..errors import InvalidInput

    if spec.tool.max_engagement is None:
        raise InvalidInput("the adaptive feed needs a bound", field="tool.max_engagement", expected="a rate in mm^3/s")
    fixed = spec.with_engagement(None)
    t, rate = engagement_of(fixed, voxel=voxel)
    return spec.with_engagement(engagement_profile(fixed.timed, t, rate))
