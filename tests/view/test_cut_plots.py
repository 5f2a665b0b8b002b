"""The figures of a cut file hold its numbers: the engagement curve's integral is the volume removed, the residual
map colours each wall vertex by its thickness, the layer bars are the layers' uncut shares."""

import numpy as np
import pytest
from oracles.cut import synthetic_cut_file

from robosculpt import schema
from robosculpt.cli import main
from robosculpt.view import cut_plots
from robosculpt.view.plots import figures_for, plot_run


@pytest.fixture(scope="module")
def cut():
    return synthetic_cut_file(removed_volume=3.0e-7)


def test_the_engagement_integral_is_the_removed_volume(cut):
    fig = cut_plots.engagement(cut)
    rate_line = fig.axes[0].lines[0].get_xydata()
    np.testing.assert_allclose(rate_line[:, 1], cut[schema.ENGAGEMENT] * 1e9)
    # two half sines of closed-form integral 150 mm^3 each (the trapezoid rule on 200 samples each: 1e-4 relative)
    assert np.trapezoid(rate_line[:, 1], rate_line[:, 0]) == pytest.approx(300.0, rel=1e-4)
    removed = fig.axes[1].lines[0].get_xydata()[:, 1]
    assert removed[-1] == pytest.approx(300.0, rel=1e-4) and np.all(np.diff(removed) >= 0)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert not any("off the scale" in x for x in texts)  # no plunge here: nothing clipped
    assert "removed: 300 mm³" in fig.axes[1].get_legend().get_texts()[0].get_text()
    spans = [p for p in fig.axes[0].patches]
    assert len(spans) == 2  # the two layers shaded
    assert texts == ["1", "2"]


def test_removed_so_far_counts_each_rate_over_the_step_ending_at_it():
    t = np.array([0.0, 1.0, 3.0, 4.0])
    rate = np.array([5.0, 1.0, 2.0, 0.5])
    np.testing.assert_allclose(cut_plots.removed_so_far(t, rate), [5.0, 6.0, 10.0, 10.5])


def test_a_plunge_is_shown_off_the_scale_not_flattening_the_rest(cut):
    plunged = dict(cut)
    rate = cut[schema.ENGAGEMENT].copy()
    rate[0] = 100 * rate.max()
    plunged[schema.ENGAGEMENT] = rate
    ax = cut_plots.engagement(plunged).axes[0]
    assert ax.get_ylim()[1] < 2 * cut[schema.ENGAGEMENT].max() * 1e9
    (note,) = [t.get_text() for t in ax.texts if "off the scale" in t.get_text()]
    assert f"peak {rate[0] * 1e9:.4g} mm³/s at t = 0 s" in note


def test_the_residual_map_colours_each_wall_vertex_by_its_thickness(cut):
    fig = cut_plots.residual_map(cut)
    above, side = fig.axes[0], fig.axes[1]
    points = above.collections[0]
    values = np.sort(np.asarray(points.get_array()))
    np.testing.assert_allclose(values, np.sort(cut[schema.WALL_THICKNESS] * 1e3))
    xy = points.get_offsets()
    v = cut[schema.CAVITY_VERTICES] * 1e3  # the access frame is the base frame here
    order = np.argsort(cut[schema.WALL_THICKNESS], kind="stable")
    np.testing.assert_allclose(xy, v[order][:, :2])
    np.testing.assert_allclose(side.collections[0].get_offsets(), v[order][:, [0, 2]])


def test_the_residual_map_is_in_the_access_frame(cut):
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 degrees about z
    o = np.array([0.1, 0.2, 0.3])
    moved = dict(cut)
    moved[schema.CAVITY_VERTICES] = cut[schema.CAVITY_VERTICES] @ rot.T + o
    moved[schema.CAVITY_FRAME] = np.c_[rot, o]
    a = cut_plots.residual_map(cut).axes[0].collections[0].get_offsets()
    b = cut_plots.residual_map(moved).axes[0].collections[0].get_offsets()
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_the_layer_bars_are_the_layers_uncut_shares(cut):
    ax = cut_plots.layer_uncut(cut).axes[0]
    heights = [p.get_height() for p in ax.patches]
    np.testing.assert_allclose(heights, cut[schema.LAYER_UNCUT_FRACTION] * 100)
    assert ax.lines[0].get_ydata()[0] == pytest.approx(float(cut[schema.UNCUT_FRACTION]) * 100)


def test_plot_of_a_cut_file_writes_png_and_pdf(cut, tmp_path, capsys):
    assert figures_for(cut) == ["engagement", "residual_map", "layer_uncut"]
    written = plot_run(cut, tmp_path / "lib") if (tmp_path / "lib").mkdir() is None else []
    assert sorted(p.name for p in written) == sorted(f"{s}.{e}" for s in figures_for(cut) for e in ("png", "pdf"))
    path = tmp_path / "cut.npz"
    schema.save(path, cut)
    assert main(["plot", str(path), "-o", str(tmp_path / "figs")]) == 0
    for stem in ("engagement", "residual_map", "layer_uncut"):
        assert (tmp_path / "figs" / f"{stem}.png").stat().st_size > 10_000
        assert (tmp_path / "figs" / f"{stem}.pdf").read_bytes().startswith(b"%PDF")
