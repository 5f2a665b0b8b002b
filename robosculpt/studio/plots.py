"""The studio's side plots of a run (uPlot through viser), with the current time marked.

Three charts, the run's curves decimated to at most :data:`PLOT_POINTS` samples:

* tracking errors |e_p| (m) and |e_o| (rad) of (5.35), log scale;
* sigma_min of J_aug and mu1 = prod(sigma) (6.1), log scale;
* the minimum distance (m) of each pair group (arm-head, arm-table, self) with the margin.

The current time is a series of its own on a fixed scale [0, 1]: -1 (below the plot, not
drawn) everywhere but at the marked sample, where it is 2: a vertical stroke across the chart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.collisions import GROUPS
from .run import StudioRun

if TYPE_CHECKING:
    import viser

__all__ = ["RunPlots", "PlotData", "plot_data", "PLOT_POINTS"]

#: Most samples per chart.
PLOT_POINTS = 800
#: Log-scale floor of the plotted values (a zero error at t = 0 has no logarithm).
FLOOR = 1e-12
_MARK = "#d62728"


@dataclass(frozen=True)
class PlotData:
    """The arrays of one chart: x (s), the named series, and the scale each series uses."""

    title: str
    t: np.ndarray
    series: tuple[tuple[str, np.ndarray, str], ...]  # (label, values, colour)
    log: bool


def _pick(t: np.ndarray) -> np.ndarray:
    stride = max(1, -(-t.shape[0] // PLOT_POINTS))
    return np.unique(np.r_[np.arange(0, t.shape[0], stride), t.shape[0] - 1])


def plot_data(done: StudioRun) -> list[PlotData]:
    """The three charts of a finished run (errors, sigma_min and mu1, distances and margin)."""
    r = done.run.result
    k = _pick(r.t)
    t = r.t[k]
    charts = [
        PlotData(
            "tracking errors",
            t,
            (("|e_p| (m)", r.err_pos_norm[k], "#1f77b4"), ("|e_o| (rad)", r.err_ori_norm[k], "#ff7f0e")),
            True,
        ),
        PlotData(
            "sigma_min and mu1",
            t,
            (("sigma_min", r.sigma[k, -1], "#2ca02c"), ("mu1", r.manipulability[k], "#9467bd")),
            True,
        ),
    ]
    c = done.collisions
    if c is not None:
        j = _pick(c.t)
        colours = dict(zip(GROUPS, ("#8c564b", "#7f7f7f", "#17becf"), strict=False))
        series = [
            (f"{g} (m)", c.min_distance[g][j], colours.get(g, "#333333")) for g in GROUPS if np.isfinite(c.min_distance[g]).all()
        ]
        series.append(("margin (m)", np.full(j.shape[0], c.margin), "#d62728"))
        charts.append(PlotData("distances and margin", c.t[j], tuple(series), False))
    return charts


def _marker(t: np.ndarray, now: float) -> np.ndarray:
    out = np.full(t.shape[0], -1.0)
    out[int(np.clip(np.searchsorted(t, now), 0, t.shape[0] - 1))] = 2.0
    return out


class RunPlots:
    """The charts in a GUI folder of a viser server; :meth:`mark` moves the current-time stroke.

    Args:
        gui: ``server.gui`` (or a folder context's gui).
    """

    def __init__(self, gui: viser.GuiApi) -> None:
        self.gui = gui
        self.charts: list[tuple[PlotData, viser.GuiUplotHandle]] = []

    def show(self, done: StudioRun) -> None:
        """Replace the charts with those of ``done``."""
        from viser import uplot

        for _, handle in self.charts:
            handle.remove()
        self.charts = []
        for chart in plot_data(done):
            values = tuple(np.maximum(v, FLOOR) if chart.log else v for _, v, _ in chart.series)
            series = [uplot.Series(label="t (s)")]
            series += [uplot.Series(label=label, stroke=colour, width=1.5) for label, _, colour in chart.series]
            series.append(uplot.Series(label="now", stroke=_MARK, width=1.0, scale="now", points={"show": False}))
            scales = {
                "x": uplot.Scale(time=False, auto=True),
                "y": uplot.Scale(distr=3) if chart.log else uplot.Scale(auto=True),
                "now": uplot.Scale(auto=False, range=(0.0, 1.0)),
            }
            axes = [uplot.Axis(), uplot.Axis(scale="y"), uplot.Axis(scale="now", show=False)]
            handle = self.gui.add_uplot(
                (chart.t, *values, _marker(chart.t, float(chart.t[0]))),
                tuple(series),
                title=chart.title,
                scales=scales,
                axes=tuple(axes),
                aspect=1.6,
            )
            self.charts.append((chart, handle))

    def mark(self, now: float) -> None:
        """Move the current-time stroke of every chart to ``now`` (s)."""
        for chart, handle in self.charts:
            values = tuple(np.maximum(v, FLOOR) if chart.log else v for _, v, _ in chart.series)
            handle.data = (chart.t, *values, _marker(chart.t, now))

    def clear(self) -> None:
        for _, handle in self.charts:
            handle.remove()
        self.charts = []
