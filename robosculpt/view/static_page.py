"""The scene as a file or a live page: :func:`export_html` (offline page), :func:`serve`, :func:`play`.

:func:`export_html` writes one self-contained page that replays the baked
animation offline; :func:`read_static_html` decodes such a page back into its
scene nodes (used by the tests, handy for users).
"""

from __future__ import annotations

import base64
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write_text
from ..model.robot import Robot
from .meshcat_server import MeshcatServer
from .run_view import RunView, SceneOptions
from .scene import Scene

__all__ = ["SceneExport", "export_html", "play", "serve", "read_static_html"]


@dataclass(frozen=True)
class SceneExport:
    """What :func:`export_html` wrote: the file, its size, the animation frames and path vertices."""

    path: Path
    bytes: int
    frames: int
    path_vertices: int
    duration_s: float
    seconds: float


def export_html(robot: Robot, run: RunView, path: str | os.PathLike[str], options: SceneOptions | None = None) -> SceneExport:
    """Write the scene with its baked animation as one HTML file that opens offline (atomic write)."""
    start = time.perf_counter()
    path = Path(path)
    with MeshcatServer() as server:
        scene = Scene(server.visualizer(), robot, run, options)
        scene.bake(play=True)
        page = scene.static_html()
    atomic_write_text(path, page)
    duration = len(scene.frames) / scene.options.fps
    return SceneExport(
        path, len(page.encode()), len(scene.frames), len(scene.path_samples), duration, time.perf_counter() - start
    )


def play(visualizer: Any, robot: Robot, run: RunView, options: SceneOptions | None = None, speed: float | None = None) -> Scene:
    """Draw the scene in a live viewer and replay ``run`` in it (``speed`` run seconds per second); returns the scene."""
    scene = Scene(visualizer, robot, run, options)
    scene.play(speed)
    return scene


def serve(
    robot: Robot,
    run: RunView,
    options: SceneOptions | None = None,
    seconds: float | None = None,
    on_ready: Callable[[MeshcatServer, Scene], None] | None = None,
) -> None:
    """Serve the scene live on 127.0.0.1 until ``seconds`` pass (None: until interrupted), then stop the server.

    ``on_ready(server, scene)`` is called once the scene is loaded (e.g. to print the URL).
    """
    with MeshcatServer() as server:
        scene = Scene(server.visualizer(), robot, run, options)
        scene.bake(play=True)
        server.set_legend(scene.legend_div())
        if on_ready is not None:
            on_ready(server, scene)
        deadline = None if seconds is None else time.monotonic() + float(seconds)
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))


_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')
_EXT = {0x12: np.uint8, 0x15: np.int32, 0x16: np.uint32, 0x17: np.float32}


def read_static_html(page: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Decode a saved meshcat page into its nodes: ``{path: {"object", "transform", "properties", "animation"}}``.

    ``object`` is the three.js JSON of ``set_object`` (typed arrays as numpy arrays),
    ``transform`` the 4x4 matrix of ``set_transform``, ``properties`` a dict of
    ``set_property`` values; the key ``""`` holds ``animation`` (the clips by path).
    """
    import umsgpack

    text = page if isinstance(page, str) and "<html" in page[:2000].lower() else Path(page).read_text(encoding="utf-8")

    def decoder(dtype: Any) -> Callable[[Any], np.ndarray]:
        return lambda ext: np.frombuffer(ext.data, dtype=dtype)

    handlers = {code: decoder(dt) for code, dt in _EXT.items()}
    nodes: dict[str, dict[str, Any]] = {}
    for blob in _COMMAND.findall(text):
        cmd = umsgpack.unpackb(base64.b64decode(blob), ext_handlers=handlers)
        kind = cmd["type"]
        path = cmd.get("path", "").strip("/")
        if path.startswith("meshcat/"):
            path = path[len("meshcat/") :]
        node = nodes.setdefault(path, {"object": None, "transform": None, "properties": {}, "animation": None})
        if kind == "set_object":
            node["object"] = cmd["object"]
        elif kind == "set_transform":
            node["transform"] = np.array(cmd["matrix"], dtype=float).reshape(4, 4).T
        elif kind == "set_property":
            node["properties"][cmd["property"]] = cmd["value"]
        elif kind == "set_animation":
            clips = {}
            for a in cmd["animations"]:
                p = a["path"].strip("/")
                clips[p[len("meshcat/") :] if p.startswith("meshcat/") else p] = a["clip"]
            node["animation"] = clips
    return nodes
