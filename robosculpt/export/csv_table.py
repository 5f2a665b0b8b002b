"""The joint trajectory as CSV: ``t, q1..qN, qdot1..qdotN``, one row a sample, after a ``#`` comment header.

::

    # robosculpt joint trajectory: run.npz, 37208 samples, robot /.../robosculpt.urdf (sha256 743d5d70a307), tool frame tool
    # columns: t [s]; q1 = joint1 [rad]; ...; q7 = joint7 [m]; qdot1 = joint1 [rad/s]; ...; qdot7 = joint7 [m/s]
    # provenance: {"format": "csv", "run": {...}, "robot": {...}, "versions": {...}, "images": {...}}
    t,q1,q2,q3,q4,q5,q6,q7,qdot1,qdot2,qdot3,qdot4,qdot5,qdot6,qdot7
    0.0,0.1234...,...

Every number is written as Python's ``repr`` of the float64 (the shortest text that reads back to the same
double), so that ``numpy.loadtxt`` / ``float()`` give the run's values bit for bit: exact by construction.
The header row holds plain names (``q1``, ...): any CSV reader takes it with ``comments="#"``; the joints and
units are in the ``# columns:`` line and the provenance's ``robot.joints``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .run import ExportRun

__all__ = ["csv_text", "write_csv", "column_names"]


def column_names(n: int) -> list[str]:
    """``t, q1..qn, qdot1..qdotn``."""
    return ["t", *(f"q{i}" for i in range(1, n + 1)), *(f"qdot{i}" for i in range(1, n + 1))]


def csv_text(run: ExportRun, prov: dict[str, Any]) -> str:
    """The CSV (module docstring) of ``run`` with the provenance ``prov`` in its header."""
    n = run.q.shape[1]
    units = run.units()
    described = ["t [s]"]
    described += [f"q{i + 1} = {name} [{units[i][0]}]" for i, name in enumerate(run.joint_names)]
    described += [f"qdot{i + 1} = {name} [{units[i][1]}]" for i, name in enumerate(run.joint_names)]
    robot = prov["robot"]
    lines = [
        f"# robosculpt joint trajectory: {Path(run.source).name}, {len(run.t)} samples, robot {robot['source']} "
        f"(sha256 {robot['sha256'][:12]}), tool frame {robot['tool_frame']}",
        "# columns: " + "; ".join(described),
        "# provenance: " + json.dumps(prov, sort_keys=True, separators=(",", ":")),
        ",".join(column_names(n)),
    ]
    rows = zip(run.t.tolist(), run.q.tolist(), run.qdot.tolist(), strict=True)
    lines += [",".join(map(repr, [t, *q, *qd])) for t, q, qd in rows]
    return "\n".join(lines) + "\n"


def write_csv(run: ExportRun, path: str | os.PathLike[str], prov: dict[str, Any]) -> Path:
    """Write :func:`csv_text` to ``path`` (UTF-8; the caller stages it, :func:`robosculpt.export.output.staged_output`)."""
    target = Path(path)
    target.write_text(csv_text(run, prov), encoding="utf-8")
    return target
