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

from dataclasses import dataclass, replace

import numpy as np

from ..task.mesh.spec import MeshTaskSpec
from ..task.mesh.timing import engagement_profile
from .cut.scene import CutScene
from .cut.simulate import simulate_cut

__all__ = ["FeedReport", "adapt_feed", "engagement_of", "feed_report", "FEED_VOXEL"]

#: Column pitch (m) of the simulation that measures the engagement: a tenth of a millimetre resolves the engaged
#: area of a millimetre burr to about a percent, at a sixteenth of the columns of the report's 0.05 mm.
FEED_VOXEL = 1e-4


@dataclass(frozen=True)
class FeedReport:
    """The milling times of the feeds (s), the bound and the largest engaged area.

    Attributes:
        max_engagement: Q (m^3/s), ``[tool] max_engagement``.
        adaptive_duration: the task at the adaptive feed.
        fixed_duration: at the fixed ``feed_rate``.
        constant_duration: at the one constant feed that keeps Q everywhere, min(feed_rate, Q / max A).
        peak_area: the largest engaged area A (m^2).
        peak_fixed: the fixed feed's largest removal rate at the nodes, max A v (m^3/s).
    """

    max_engagement: float
    adaptive_duration: float
    fixed_duration: float
    constant_duration: float
    peak_area: float
    peak_fixed: float

    def rows(self) -> list[tuple[str, str]]:
        return [
            (
                "milling time",
                f"{self.adaptive_duration:.4g} s at the adaptive feed (max_engagement {self.max_engagement * 1e9:.4g} mm^3/s); "
                f"{self.fixed_duration:.4g} s at the fixed feed (up to {self.peak_fixed * 1e9:.4g} mm^3/s), "
                f"{self.constant_duration:.4g} s at the constant feed that keeps the bound",
            )
        ]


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


def feed_report(spec: MeshTaskSpec) -> FeedReport | None:
    """The milling times of an adapted spec (:func:`adapt_feed`) against the fixed feed; None if it is not adapted."""
    profile, q = spec.engagement, spec.tool.max_engagement
    if profile is None or q is None:
        return None
    fixed = spec.with_engagement(None)
    peak_area = float(profile.area.max()) if len(profile.area) else 0.0
    steady = min(spec.tool.feed_rate, q / peak_area) if peak_area > 0 else spec.tool.feed_rate
    constant = replace(fixed, tool=replace(spec.tool, feed_rate=steady, max_engagement=None), plan=fixed.layer_plan)
    timed = fixed.timed
    v_fixed = np.gradient(timed.node_s, timed.node_t) if len(timed.node_t) > 1 else np.zeros(1)
    peak_fixed = float((np.interp(timed.node_s, profile.s, profile.area) * v_fixed).max())
    return FeedReport(q, spec.duration, fixed.duration, constant.duration, peak_area, peak_fixed)
