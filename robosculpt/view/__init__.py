"""Seeing results (consumes results only): text tables, the thesis's figures, the 3-D scene, the static page.

* :mod:`~robosculpt.view.text`: every table and message the CLI prints;
* :mod:`~robosculpt.view.plots`: the thesis's figures, chosen by the result file's schema;
* :class:`RunView`, :class:`Scene`, :class:`MeshcatServer`, :func:`export_html`: the 3-D scene,
  live on 127.0.0.1 or as one offline page; :func:`screenshot`: headless Chromium;
* :mod:`~robosculpt.view.scene_items`: the scene described once (cavity, patient, paths, frames), drawn by
  :class:`Scene` (meshcat) and by the studio's viser scene.

``view`` runs neither the IK nor an analysis: the report (:mod:`robosculpt.report`) and the studio
(:mod:`robosculpt.studio`) are the front-ends that run the pipeline and hand its results here.

Each name is imported on first use (:mod:`robosculpt._lazy`): ``robosculpt ik`` prints its tables
through :mod:`~robosculpt.view.text` without importing the scene or the figures.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from . import plots
    from .browser import CHROMIUM_FLAGS, Screenshot, find_chromium, screenshot, session_processes
    from .meshcat_server import MeshcatServer
    from .nodes import COLOURS, PATHS
    from .run_view import RunView, SceneOptions, decimate
    from .safety import SafetyTrack
    from .scene import Scene
    from .static_page import SceneExport, export_html, play, read_static_html, serve
    from .text import (
        collision_rows,
        collision_text,
        failure_text,
        format_vector,
        ik_summary_rows,
        table,
        task_summary_rows,
        violation_lines,
    )

#: Each name and the module that defines it, imported on first use.
_EXPORTS = {
    "plots": ".plots",
    "CHROMIUM_FLAGS": ".browser",
    "Screenshot": ".browser",
    "find_chromium": ".browser",
    "screenshot": ".browser",
    "session_processes": ".browser",
    "MeshcatServer": ".meshcat_server",
    "COLOURS": ".nodes",
    "PATHS": ".nodes",
    "RunView": ".run_view",
    "SceneOptions": ".run_view",
    "decimate": ".run_view",
    "SafetyTrack": ".safety",
    "Scene": ".scene",
    "SceneExport": ".static_page",
    "export_html": ".static_page",
    "play": ".static_page",
    "read_static_html": ".static_page",
    "serve": ".static_page",
    "collision_rows": ".text",
    "collision_text": ".text",
    "failure_text": ".text",
    "format_vector": ".text",
    "ik_summary_rows": ".text",
    "table": ".text",
    "task_summary_rows": ".text",
    "violation_lines": ".text",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
