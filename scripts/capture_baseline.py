"""Record what the CLI prints and writes, to prove later that a change moved none of it.

Runs each command of ``COMMANDS`` with ``python -m robosculpt`` in a fresh folder and
writes ``tests/data/baseline.json``: the exit status, the printed lines (timings and
absolute paths dropped, see :func:`normalise`) and, for every output file, the dtype,
shape and sha256 of each array (wall-clock arrays excluded). ``tests/cli/test_thesis_mode.py``
reruns the same commands and asserts 0 difference. Regenerate only when a change is
meant to move the numbers, and say so in the commit. Edits by hand since the move:

* the exit status of ``ik --check-collisions``, ``collisions`` and ``report`` became 4 (safety
  margin violated) with the any-robot issue;
* the two maps' commands gained ``--engine pinocchio`` when the numba engine became the
  default (issue 15): the engine they were recorded with still gives them bit for bit. The
  default engine's two maps (``*_kernel``) were recorded then with ``--only``.

    python scripts/capture_baseline.py [--only NAME ...]
"""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

COMMANDS: dict[str, dict] = {
    "ik_task1": {"argv": ["ik", "task1", "-o", "ik1.npz", "--quiet"], "files": ["ik1.npz"]},
    "ik_task2": {"argv": ["ik", "task2", "-o", "ik2.npz", "--quiet"], "files": ["ik2.npz"]},
    "ik_task1_accurate": {
        "argv": ["ik", "task1", "--integrator", "accurate", "--rate", "100", "-o", "ika.npz", "--quiet"],
        "files": ["ika.npz"],
    },
    "ik_task1_collisions": {"argv": ["ik", "task1", "--check-collisions", "-o", "ikc.npz", "--quiet"], "files": ["ikc.npz"]},
    "collisions_task1": {"argv": ["collisions", "ikc.npz", "--stride", "4"], "files": [], "after": "ik_task1_collisions"},
    "manipulability": {
        "argv": ["manipulability", "--samples", "20000", "--grid", "0.01", "--engine", "pinocchio", "-o", "map.npz", "--quiet"],
        "files": ["map.npz"],
    },
    "manipulability_filtered": {
        "argv": [
            "manipulability",
            "--samples",
            "20000",
            "--thesis-filter",
            "--jacobian",
            "geometric",
            "--engine",
            "pinocchio",
            "-o",
            "mapf.npz",
        ],
        "files": ["mapf.npz"],
    },
    "manipulability_kernel": {
        "argv": ["manipulability", "--samples", "20000", "--grid", "0.01", "-o", "mapk.npz", "--quiet"],
        "files": ["mapk.npz"],
    },
    "manipulability_filtered_kernel": {
        "argv": ["manipulability", "--samples", "20000", "--thesis-filter", "--jacobian", "geometric", "-o", "mapfk.npz"],
        "files": ["mapfk.npz"],
    },
    "placement": {"argv": ["placement", "-o", "place.npz"], "files": ["place.npz"]},
    "placement_search": {
        "argv": [
            "placement",
            "--origins",
            "-0.15",
            "0",
            "0.15",
            "-0.12",
            "0",
            "0.18",
            "--tilts",
            "0",
            "0.1",
            "--check-collisions",
            "-o",
            "place2.npz",
        ],
        "files": ["place2.npz"],
    },
    "task_task2": {"argv": ["task", "task2", "-o", "task2.npz"], "files": ["task2.npz"]},
    "report_task1": {"argv": ["report", "task1", "-o", "rep", "--quiet"], "files": ["rep/run.npz", "rep/summary.json"]},
}

#: Arrays and summary keys that hold wall-clock times, or where and with which release it ran
#: (the checkout's absolute paths, the version), not what it computed.
UNRECORDED_KEYS = {
    "step_time",
    "seconds",
    "step_time_us",
    "total_time_s",
    "robot_source",
    "robot_package_dirs",
    "robosculpt_version",
}
_DROP = re.compile(r"time per step|us per configuration|us per sample|\d ms\)|files beside it in|^\s+robot\s")


def normalise(stdout: str) -> list[str]:
    """Printed lines without the ones that hold wall-clock times or absolute paths."""
    return [line.rstrip() for line in stdout.splitlines() if not _DROP.search(line)]


def digest_file(path: Path) -> dict:
    """{array: [dtype, shape, sha256]} of an .npz; the JSON itself (timings dropped) for .json."""
    if path.suffix == ".json":
        data = json.loads(path.read_text())
        return {k: v for k, v in data.items() if k not in UNRECORDED_KEYS}
    out = {}
    with np.load(path, allow_pickle=False) as z:
        for k in sorted(z.files):
            if k in UNRECORDED_KEYS:
                continue
            a = np.ascontiguousarray(z[k])
            out[k] = [a.dtype.str, list(a.shape), hashlib.sha256(a.tobytes()).hexdigest()]
    return out


def run_all(runner, only=None) -> dict:
    """Run every command (or those named in ``only``, and what they need) with ``runner(argv, cwd) -> (status, stdout)``."""
    record = {}
    wanted = set(only or COMMANDS)
    wanted |= {COMMANDS[n]["after"] for n in list(wanted) if n in COMMANDS and "after" in COMMANDS[n]}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        for name, cmd in COMMANDS.items():
            if name not in wanted:
                continue
            status, stdout = runner(cmd["argv"], cwd)
            record[name] = {
                "argv": cmd["argv"],
                "status": status,
                "stdout": normalise(stdout),
                "files": {f: digest_file(cwd / f) for f in cmd["files"]},
            }
    return record


def _subprocess_runner(argv, cwd):
    proc = subprocess.run([sys.executable, "-m", "robosculpt", *argv], cwd=cwd, capture_output=True, text=True)
    return proc.returncode, proc.stdout


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="record these commands, keep the others' records")
    args = parser.parse_args()
    out = Path(__file__).resolve().parent.parent / "tests" / "data" / "baseline.json"
    record = run_all(_subprocess_runner, args.only)
    if args.only:
        unknown = sorted(set(args.only) - set(COMMANDS))
        if unknown:
            parser.error(f"no such command: {', '.join(unknown)}")
        record = json.loads(out.read_text()) | record
        record = {name: record[name] for name in COMMANDS}
    out.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
