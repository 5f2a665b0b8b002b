"""The milling times of an adaptively fed mesh task against the fixed and the constant feed (issue 23, item 7).

Pure timing of the task's own engagement profile (:class:`~robosculpt.task.mesh.timing.Engagement`): nothing is
simulated here (:mod:`robosculpt.analysis.feed` measures the profile with the cut simulation).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .spec import MeshTaskSpec

__all__ = ["FeedReport", "feed_report"]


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
