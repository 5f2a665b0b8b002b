"""The scene of a simulated cut alone (``robosculpt view CUT.npz``): the cavity and its critical structures, the
removed volume, the residual material coloured by its thickness and the achieved burr path, without the arm.

The items are :mod:`robosculpt.view.scene_items`' (drawn by :mod:`robosculpt.view.meshcat_draw`), shifted so that
the cavity's centre is at meshcat's origin, which its camera looks at, and the camera is put above the opening
along the access frame's z axis. A cut file's ``cut_source`` (the run it simulated) is never opened.
"""

from __future__ import annotations

import html as html_lib
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import schema
from .._validate import positive_int
from ..errors import InvalidInput
from ..io import atomic_write_text
from ..task.mesh.cavity import meshes_from_arrays
from .meshcat_draw import draw_items
from .meshcat_server import MeshcatServer
from .nodes import COLOURS, PATHS, ROOT, translation
from .run_view import decimate
from .scene_items import Item, Polyline, achieved_item, cavity_items, cut_items
from .static_page import SceneExport

__all__ = ["CutView", "export_cut_html", "serve_cut"]


@dataclass(frozen=True)
class CutView:
    """A cut file as the scene sees it.

    Attributes:
        name: The task's name (the page's title).
        cut: The file's arrays.
        show_residual: Whether the residual material is shown at start.
        path_points: The most vertices of the burr path (:func:`robosculpt.view.run_view.decimate`).
    """

    name: str
    cut: Mapping[str, Any]
    show_residual: bool = True
    path_points: int = 4000

    @classmethod
    def from_arrays(
        cls, data: Mapping[str, Any], source: str = "cut file", show_residual: bool = True, path_points: int = 4000
    ) -> CutView:
        """From a ``cut`` file's arrays (the cavity's mesh and frame needed)."""
        missing = [k for k in (schema.CAVITY_VERTICES, schema.CAVITY_FACES, schema.CAVITY_FRAME) if k not in data]
        if missing:
            raise InvalidInput("the cut file lacks the cavity to draw", field=f"{source}: {missing[0]}", value=missing)
        name = str(data[schema.TASK_NAME]) if schema.TASK_NAME in data else Path(source).stem
        return cls(name, data, show_residual, positive_int(path_points, "path_points"))

    def items(self) -> list[Item]:
        """The cavity and critical structures, the removed volume, the residual material and the burr path (m, base frame)."""
        path = np.asarray(self.cut[schema.BURR_CENTRE], dtype=float)
        items = cavity_items(None, meshes_from_arrays(self.cut)) + cut_items(
            self.cut, path=False, show_residual=self.show_residual
        )
        return items + [achieved_item(path[decimate(len(path), self.path_points)])]

    def centre(self) -> np.ndarray:
        """The middle of the cavity's bounding box (m)."""
        v = np.asarray(self.cut[schema.CAVITY_VERTICES], dtype=float)
        return np.asarray(0.5 * (v.min(axis=0) + v.max(axis=0)))

    def legend_html(self) -> str:
        f = self.cut

        def swatch(colour: int, label: str) -> str:
            return f'<span style="color:#{colour:06x}">&#9632;</span> {html_lib.escape(label)}'

        thick = np.asarray(f[schema.RESIDUAL_THICKNESS], dtype=float)
        top = float(thick.max()) * 1e3 if thick.size else 0.0
        rows = [
            f"<b>{html_lib.escape(self.name)}: simulated cut</b>",
            f"uncut {float(f[schema.UNCUT_FRACTION]):.1%} of the cavity, "
            f"{float(f[schema.UNCUT_REACHABLE_FRACTION]):.1%} of the reachable part",
            f"max overcut {float(f[schema.MAX_OVERCUT]) * 1e3:.3f} mm, {float(f[schema.OVERCUT_VOLUME]) * 1e9:.3g} mm^3",
            swatch(COLOURS["cone"], "cavity"),
            swatch(COLOURS["critical"], "critical structures"),
            swatch(COLOURS["removed"], "removed volume"),
            swatch(COLOURS["residual"][0], "residual material, 0 mm thick")
            + " .. "
            + swatch(COLOURS["residual"][1], f"{top:.2f} mm"),
            swatch(COLOURS["achieved"], "achieved burr path"),
        ]
        return "<br>".join(rows)

    def legend_div(self) -> str:
        return (
            '<div id="robosculpt-legend" style="position:absolute;left:8px;bottom:8px;padding:6px 9px;'
            "background:rgba(255,255,255,0.85);font:12px/1.45 sans-serif;border-radius:4px;"
            f'pointer-events:none;z-index:10">{self.legend_html()}</div>'
        )

    def draw(self, vis: Any) -> int:
        """Send the scene to a ``meshcat.Visualizer``; returns the burr path's vertices."""
        vis.set_transform(translation(-self.centre()))
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        vis["/Background"].set_property("bottom_color", [0.86, 0.88, 0.91])
        items = self.items()
        draw_items(vis, items)
        vis[f"{ROOT}/cavity"].set_property("visible", True)
        frame = np.asarray(self.cut[schema.CAVITY_FRAME], dtype=float)
        v = np.asarray(self.cut[schema.CAVITY_VERTICES], dtype=float)
        radius = float(np.linalg.norm(v - self.centre(), axis=1).max())
        up, side = frame[:, 2], frame[:, 0]
        view = up + 0.45 * side  # above the opening, a little to the side: the wall and the floor both seen
        dx, dy, dz = 1.1 * radius / np.sin(np.deg2rad(37.5)) * view / np.linalg.norm(view)
        vis["/Cameras/default"].set_transform(np.eye(4))
        vis["/Cameras/default/rotated/<object>"].set_property("position", [float(dx), float(dz), float(-dy)])
        return sum(len(item.points) for item in items if isinstance(item, Polyline) and item.key == "achieved")

    def static_html(self, vis: Any) -> str:
        page = str(vis.static_html())
        title = html_lib.escape(f"robosculpt - {self.name}: cut")
        page = page.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)
        return page.replace("</body>", self.legend_div() + "\n</body>", 1)


#: The nodes the cut's items use (for readers of the page).
NODES = {key: PATHS[key] for key in ("removed", "residual", "achieved", "cavity_mesh")}


def export_cut_html(view: CutView, path: str | os.PathLike[str]) -> SceneExport:
    """Write the cut's scene as one HTML file that opens offline (atomic write)."""
    start = time.perf_counter()
    path = Path(path)
    with MeshcatServer() as server:
        vis = server.visualizer()
        vertices = view.draw(vis)
        page = view.static_html(vis)
    atomic_write_text(path, page)
    return SceneExport(path, len(page.encode()), 0, vertices, 0.0, time.perf_counter() - start)


def serve_cut(view: CutView, seconds: float | None = None, on_ready: Callable[[MeshcatServer], None] | None = None) -> None:
    """Serve the cut's scene live on 127.0.0.1 until ``seconds`` pass (None: until interrupted)."""
    with MeshcatServer() as server:
        view.draw(server.visualizer())
        server.set_legend(view.legend_div())
        if on_ready is not None:
            on_ready(server)
        deadline = None if seconds is None else time.monotonic() + float(seconds)
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))
