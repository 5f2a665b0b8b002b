"""Seeing results (consumes results only): text tables, the thesis's figures, the meshcat scene, the report.

* :mod:`~robosculpt.view.text`: every table and message the CLI prints;
* :mod:`~robosculpt.view.plots`: the thesis's figures, chosen by the result file's schema;
* :class:`RunView`, :class:`Scene`, :class:`MeshcatServer`, :func:`export_html`: the 3-D scene,
  live on 127.0.0.1 or as one offline page; :func:`screenshot`: headless Chromium;
* :func:`write_report`: task -> IK -> collisions -> figures -> scene -> ``index.html``.

matplotlib and meshcat are imported when a figure or a scene is made, not on import.
"""

from . import plots
from .browser import CHROMIUM_FLAGS, Screenshot, find_chromium, screenshot, session_processes
from .meshcat_server import MeshcatServer
from .nodes import COLOURS, PATHS
from .report import Report, write_report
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

__all__ = [
    "plots",
    "CHROMIUM_FLAGS",
    "Screenshot",
    "find_chromium",
    "screenshot",
    "session_processes",
    "MeshcatServer",
    "COLOURS",
    "PATHS",
    "Report",
    "write_report",
    "RunView",
    "SceneOptions",
    "decimate",
    "SafetyTrack",
    "Scene",
    "SceneExport",
    "export_html",
    "play",
    "read_static_html",
    "serve",
    "collision_rows",
    "collision_text",
    "failure_text",
    "format_vector",
    "ik_summary_rows",
    "table",
    "task_summary_rows",
    "violation_lines",
]
