"""The report's ``index.html``: the summary table, the scene (linked, embedded, its screenshot), the figures, the files."""

from __future__ import annotations

import html
from pathlib import Path

from ..view import plots

__all__ = ["index_html"]

_STYLE = """
body { font: 14px/1.5 system-ui, sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td { border-bottom: 1px solid #ddd; padding: 3px 10px; vertical-align: top; }
td:first-child { color: #555; white-space: nowrap; }
.bad { color: #b00; font-weight: 600; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; border: 1px solid #eee; }
iframe { width: 100%; height: 620px; border: 1px solid #ccc; }
"""


def index_html(
    title: str, rows: list[tuple[str, str]], figures: list[Path], folder: Path, extra_files: list[Path], screenshot: Path | None
) -> str:
    def cell(value: str) -> str:
        cls = ' class="bad"' if ("VIOLATED" in value or "stopped" in value.lower()) else ""
        return f"<td{cls}>{html.escape(value)}</td>"

    table = "\n".join(f"<tr><td>{html.escape(k)}</td>{cell(v)}</tr>" for k, v in rows)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        "<h2>Summary</h2>",
        f"<table>{table}</table>",
        '<h2>Scene</h2><p><a href="scene.html">Open the scene</a> (meshcat, offline; drag to orbit, '
        "the Animations panel under Open Controls replays the run).</p>",
    ]
    if screenshot is not None:
        parts.append(f'<figure><img src="{screenshot.name}" alt="scene screenshot"></figure>')
    parts.append('<iframe src="scene.html" title="scene"></iframe>')
    parts.append("<h2>Figures</h2>")
    for png in figures:
        rel = png.relative_to(folder).as_posix()
        pdf = png.with_suffix(".pdf").relative_to(folder).as_posix()
        parts.append(
            f'<figure><img src="{rel}" alt="{html.escape(png.stem)}"><figcaption>'
            f"{html.escape(plots.CAPTIONS.get(png.stem, png.stem))} "
            f'(<a href="{pdf}">PDF</a>)</figcaption></figure>'
        )
    parts.append("<h2>Files</h2><ul>")
    for f in extra_files:
        rel = f.relative_to(folder).as_posix()
        parts.append(f'<li><a href="{rel}">{html.escape(rel)}</a></li>')
    parts.append("</ul></body></html>")
    return "\n".join(parts)
