"""The scene of a simulated cut (issue 23): the removed volume, the residual material coloured by its thickness and
the burr path, read back from the exported page (what the browser gets), and seen by headless Chromium."""

import numpy as np
import pytest
from oracles.cut import synthetic_cut_file

from robosculpt import schema
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.view import PATHS, find_chromium, read_static_html
from robosculpt.view.cut_scene import CutView, export_cut_html
from robosculpt.view.nodes import COLOURS
from robosculpt.view.scene_items import Mesh, cut_items, thickness_colours

needs_chromium = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed (apt-get install -y chromium)")


def _rgb(colour):
    return np.array([(colour >> 16) & 255, (colour >> 8) & 255, colour & 255]) / 255.0


@pytest.fixture(scope="module")
def cut():
    return synthetic_cut_file()


def test_the_thickness_ramp_runs_from_thin_to_thick():
    c = thickness_colours(np.array([0.0, 0.5e-4, 1e-4, 3e-4]), 1e-4)
    thin, thick = (_rgb(x) for x in COLOURS["residual"])
    np.testing.assert_allclose(c[0], thin)
    np.testing.assert_allclose(c[1], 0.5 * (thin + thick))
    np.testing.assert_allclose(c[2], thick)
    np.testing.assert_allclose(c[3], thick)  # beyond the thickest: clipped


def test_the_cut_items_are_the_files_surfaces(cut):
    items = {item.key: item for item in cut_items(cut)}
    assert set(items) == {"removed", "residual", "achieved"}
    residual = items["residual"]
    assert isinstance(residual, Mesh) and residual.colours is not None
    np.testing.assert_array_equal(residual.vertices, cut[schema.RESIDUAL_VERTICES])
    top = cut[schema.RESIDUAL_THICKNESS].max()
    np.testing.assert_allclose(residual.colours, thickness_colours(cut[schema.RESIDUAL_THICKNESS], top))
    np.testing.assert_array_equal(items["achieved"].points, cut[schema.BURR_CENTRE])
    assert {item.key for item in cut_items(cut, path=False)} == {"removed", "residual"}


@pytest.mark.subprocess
def test_the_page_holds_the_residual_with_vertex_colours(cut, tmp_path):
    out = export_cut_html(CutView.from_arrays(cut, "cut.npz"), tmp_path / "cut.html")
    nodes = read_static_html(out.path)
    node = nodes[PATHS["residual"]]["object"]
    attrs = node["geometries"][0]["data"]["attributes"]
    position = np.asarray(attrs["position"]["array"], dtype=float).reshape(-1, 3)
    colour = np.asarray(attrs["color"]["array"], dtype=float).reshape(-1, 3)
    np.testing.assert_allclose(position, cut[schema.RESIDUAL_VERTICES], atol=1e-9)  # float32 of mm-sized numbers
    top = cut[schema.RESIDUAL_THICKNESS].max()
    np.testing.assert_allclose(colour, thickness_colours(cut[schema.RESIDUAL_THICKNESS], top), atol=1e-6)
    assert node["materials"][0]["vertexColors"] in (True, 2)  # meshcat sends three.js's old VertexColors = 2
    path = nodes[PATHS["achieved"]]["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    assert len(path) == 3 * len(cut[schema.T]) and out.path_vertices == len(cut[schema.T])  # 400 samples: all kept
    few = export_cut_html(CutView.from_arrays(cut, "cut.npz", path_points=50), tmp_path / "few.html")
    kept = read_static_html(few.path)[PATHS["achieved"]]["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    expected = cut[schema.BURR_CENTRE][np.r_[np.arange(0, 400, 8), 399]]  # every 8th (ceil(400 / 50)) and the last
    np.testing.assert_allclose(np.asarray(kept, dtype=float).reshape(-1, 3), expected, atol=1e-9)
    removed = nodes[PATHS["removed"]]["object"]["materials"][0]
    assert removed["opacity"] < 1 and removed["depthWrite"] is False
    assert any(p.startswith(PATHS["cavity_mesh"]) for p in nodes)  # the cavity, drawn as in a run's scene
    # the scene is shifted so that the cavity's centre is at the origin the camera looks at
    v = cut[schema.CAVITY_VERTICES] + [0.1, -0.2, 0.3]
    moved = {**cut, schema.CAVITY_VERTICES: v}
    shifted = read_static_html(export_cut_html(CutView.from_arrays(moved, "cut.npz"), tmp_path / "moved.html").path)
    np.testing.assert_allclose(shifted["meshcat"]["transform"][:3, 3], -0.5 * (v.min(0) + v.max(0)), atol=1e-12)


def test_view_refuses_a_cut_with_a_window_or_another_cut(cut, tmp_path, capsys):
    path = tmp_path / "cut.npz"
    schema.save(path, cut)
    assert main(["view", str(path), "--html", str(tmp_path / "a.html"), "--window", "0", "1"]) == 2
    assert "--window" in capsys.readouterr().err
    with pytest.raises(InvalidInput):
        CutView.from_arrays({k: v for k, v in cut.items() if k != schema.CAVITY_FRAME}, "cut.npz")


def _residual_pixels(png):
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, b = a[..., 0], a[..., 2]
    return int(((b > 140) & (b - r > 60) & (r < 130)).sum())  # the cyan .. violet ramp; the cavity is orange


@pytest.mark.browser
@pytest.mark.subprocess
@needs_chromium
def test_a_screenshot_of_view_cut_shows_the_residual(cut, tmp_path, capsys):
    path = tmp_path / "cut.npz"
    schema.save(path, cut)
    assert main(["view", str(path), "--screenshot", str(tmp_path / "cut.png")]) == 0
    shown = _residual_pixels(tmp_path / "cut.png")
    hidden_page = export_cut_html(CutView.from_arrays(cut, "cut.npz", show_residual=False), tmp_path / "hidden.html")
    from robosculpt.view import screenshot

    hidden = _residual_pixels(screenshot(hidden_page.path, tmp_path / "hidden.png", wait_ms=200).path)
    assert shown > 5000 and hidden < shown / 10, (shown, hidden)
