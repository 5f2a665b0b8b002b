"""Record what the CLI prints and writes, to prove later that a change moved none of it.

Runs each command of ``COMMANDS`` with ``python -m robosculpt`` in a fresh folder and writes
two files:

* ``tests/data/baseline.json``: the exit status, the printed lines (timings and absolute paths
  dropped, see :func:`normalise`) and, for every array of every output file, its dtype, shape,
  scale (largest finite ``|x|``) and sha256 (wall-clock and provenance arrays excluded); JSON
  outputs entry by entry;
* ``tests/data/baseline_arrays.npz``: the arrays themselves, every k-th row (at most
  ``MAX_ROWS``), the last row and, for float arrays, the rows that hold each column's extremes.

Two checks read them, for two different questions:

* **Does the change move thesis mode on this machine?** Bit for bit, the developer's check:
  ``python scripts/capture_baseline.py --check`` reruns every command and compares each array's
  sha256 with the record. It holds only on the machine (CPU, BLAS, wheels) that recorded it; on
  another one, record the old code first (``--out before.json`` at the old commit), then check
  the new code against it (``--check --against before.json``).
* **Does the package compute the same numbers on any machine?** ``tests/cli/test_thesis_mode.py``
  reruns the commands and compares the recorded rows within :func:`tolerance` and the printed
  numbers to the last digit printed. CPUs and BLAS builds differ in the last bit (numpy picks
  its SIMD transcendental functions, OpenBLAS its kernels, numba its instructions by CPU), and
  the closed loop carries that difference along the run without growing it.

Regenerate the record only when a change is meant to move the numbers, and say so in the
commit. ``--only NAME ...`` records those commands and keeps the others' records.

    python scripts/capture_baseline.py [--only NAME ...] [--out FILE]
    python scripts/capture_baseline.py --check [--against FILE] [--only NAME ...]
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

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
#: (the checkout's absolute paths, the versions of the package and its numerical stack), not
#: what it computed.
UNRECORDED_KEYS = {
    "step_time",
    "seconds",
    "step_time_us",
    "total_time_s",
    "robot_source",
    "robot_package_dirs",
    "source",
    "package_dirs",
    "robosculpt_version",
    "software_versions",
}
_DROP = re.compile(r"time per step|us per configuration|us per sample|\d ms\)|files beside it in|^\s+robot\s")

#: The record's header, beside the commands: which machine and stack recorded it.
META = "_recorded_with"

#: Rows of an array kept in ``baseline_arrays.npz`` (every k-th one), besides the last row and the extremes.
MAX_ROWS = 400

#: How far an array may move across machines, as a fraction of its scale (its largest finite |x|).
#: The default holds for what is computed directly (joint angles, poses, singular values): one step
#: of the thesis loop rounds to about 1e-16, and the closed loop keeps that difference from growing
#: (measured with numpy's SIMD dispatch cut to its baseline, another OpenBLAS kernel and numba's
#: generic CPU: q moved by 6e-15 of its scale over Task 2's 60,001 steps). Rates taken by a forward
#: difference over dt (5.26), and what is computed from them, lose log10(1/dt) digits to
#: cancellation, and their second difference as many again (measured 5e-12 and 3e-10).
RELATIVE_TOLERANCE = {"default": 1e-12, "qdot": 1e-9, "qdot_norm": 1e-9, "w": 1e-9, "q7dot": 1e-9, "qddot": 1e-7}

#: Arrays bounded in their own units (m, rad), whatever their scale:
#: * tracking errors are differences of nearly equal quantities (positions of about 0.3 m, unit
#:   vectors): their scale is their own smallness (measured 1.5e-14 at most);
#: * distances to the ellipsoid head come from coal's GJK, which stops at its tolerance (1e-6): the
#:   last bits of its input change the iterate it stops at (measured 8.2e-7 m).
ABSOLUTE_TOLERANCE = {
    "err_pos": 1e-12,
    "err_ori": 1e-12,
    "err_prismatic": 1e-12,
    "err_axis": 1e-12,
    "min_distance_arm_head": 1e-5,
    "min_distance_arm_table": 1e-5,
    "min_distance_self": 1e-5,
}

#: JSON entries (patterns of their dotted paths) bounded like the arrays above; other numbers: 1e-9 relative.
#: A verdict's checks hold the same GJK distances (arm-head, self), and their margins, in m.
JSON_ABSOLUTE_TOLERANCE = {r"\.collisions\.min_distance_m\.": 1e-5, r"\.verdict\.checks\[\d+\]\.value_m$": 1e-5}
#: JSON entries not compared: where an extremum was reached (as :data:`_ARGEXTREMUM` in printed lines).
JSON_ARGEXTREMUM = re.compile(r"\.verdict\.checks\[\d+\]\.time_s$")

#: Printed numbers below this are noise at the machine's precision (e.g. a residual ``|e| = 1.3e-16``).
PRINTED_NOISE_FLOOR = 1e-12

#: Where an extremum was reached (``min 0.043 m at t = 11.91 s``) is not compared in printed lines:
#: a flat extremum (a distance constant over the run) is reached anywhere the last bit says, and the
#: arrays it is taken from are compared above. First crossings (``first at t = 7.67 s``) are compared.
_ARGEXTREMUM = re.compile(r"(?<!first )\bat t = [-+0-9.eE]+ s")


def _array_kind(name: str) -> str:
    """The tolerance class of an array: its name without a placement's index (``qdot_norm_1``: ``qdot_norm``)."""
    return re.sub(r"_\d+$", "", name)


def tolerance(name: str, scale: float) -> float:
    """The largest difference an array ``name`` of the given scale may show across machines."""
    kind = _array_kind(name)
    if kind in ABSOLUTE_TOLERANCE:
        return ABSOLUTE_TOLERANCE[kind]
    return RELATIVE_TOLERANCE.get(kind, RELATIVE_TOLERANCE["default"]) * scale


def normalise(stdout: str) -> list[str]:
    """Printed lines without the ones that hold wall-clock times or absolute paths."""
    return [line.rstrip() for line in stdout.splitlines() if not _DROP.search(line)]


# ---------------------------------------------------------------- arrays


def _sha256(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def _scale(a: np.ndarray) -> float:
    if a.dtype.kind != "f" or a.size == 0:
        return 0.0
    finite = a[np.isfinite(a)]
    return float(np.abs(finite).max()) if finite.size else 0.0


def sampled_rows(a: np.ndarray) -> np.ndarray:
    """The rows of ``a`` kept in the record: every k-th, the last and each column's extremes (floats)."""
    n = a.shape[0] if a.ndim else 1
    if a.ndim == 0 or n <= MAX_ROWS:
        return np.arange(n)
    rows = {*range(0, n, math.ceil(n / MAX_ROWS)), n - 1}
    if a.dtype.kind == "f":
        flat = a.reshape(n, -1)
        flat = np.where(np.isfinite(flat), flat, 0.0)
        rows |= {int(i) for i in flat.argmax(axis=0)} | {int(i) for i in flat.argmin(axis=0)}
    return np.array(sorted(rows), dtype=np.int64)


def _rows(a: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return a if a.ndim == 0 else a[rows]


def _recorded(value: Any) -> Any:
    """A JSON output without its :data:`UNRECORDED_KEYS`, at any depth (``robot.source`` is a path)."""
    if isinstance(value, dict):
        return {k: _recorded(v) for k, v in value.items() if k not in UNRECORDED_KEYS}
    if isinstance(value, list):
        return [_recorded(v) for v in value]
    return value


def record_file(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """The record of one output file: ({array: meta}, {array: sampled rows, array@rows: their indices}).

    A ``.json`` output is recorded as its entries (wall-clock, path and version entries dropped at any depth).
    """
    if path.suffix == ".json":
        return _recorded(json.loads(path.read_text())), {}
    meta: dict[str, Any] = {}
    samples: dict[str, np.ndarray] = {}
    with np.load(path, allow_pickle=False) as z:
        for k in sorted(z.files):
            if k in UNRECORDED_KEYS:
                continue
            a = z[k]
            rows = sampled_rows(a)
            meta[k] = {"dtype": a.dtype.str, "shape": list(a.shape), "scale": _scale(a), "sha256": _sha256(a)}
            samples[k] = _rows(a, rows)
            samples[k + "@rows"] = rows
    return meta, samples


def compare_array(name: str, got: np.ndarray, meta: dict, rows: np.ndarray, want: np.ndarray) -> str | None:
    """Why ``got`` is not the recorded array (dtype, shape, non-finite entries, a value beyond
    :func:`tolerance`), or None. Non-float arrays (counts, flags, names) are compared exactly."""
    if got.dtype.str != meta["dtype"] or list(got.shape) != meta["shape"]:
        return f"{name}: {got.dtype.str}{list(got.shape)}, was {meta['dtype']}{meta['shape']}"
    sample = _rows(got, rows)
    if got.dtype.kind != "f":
        return None if np.array_equal(sample, want) else f"{name}: entries changed"
    same_nonfinite = np.array_equal(np.isnan(sample), np.isnan(want)) and np.array_equal(
        np.where(np.isinf(sample), sample, 0.0), np.where(np.isinf(want), want, 0.0)
    )
    if not same_nonfinite:
        return f"{name}: its NaN or infinite entries changed"
    finite = np.isfinite(want)
    worst = float(np.abs(sample[finite] - want[finite]).max()) if finite.any() else 0.0
    allowed = tolerance(name, meta["scale"])
    return None if worst <= allowed else f"{name}: moved by {worst:.3e} (allowed {allowed:.1e}, scale {meta['scale']:.3e})"


def compare_json(got: Any, want: Any, where: str = "") -> list[str]:
    """Entries of a JSON output that changed: numbers beyond 1e-9 relative (1e-12 absolute, or
    :data:`JSON_ABSOLUTE_TOLERANCE`), sentences whose words or printed numbers changed (as printed lines are
    compared), anything else at all. Entries may be added, none lost."""
    if isinstance(want, dict):
        if not isinstance(got, dict):
            return [f"{where}: no longer a table"]
        out = [f"{where}.{k}: lost" for k in want if k not in got]
        return out + [d for k, v in want.items() if k in got for d in compare_json(got[k], v, f"{where}.{k}")]
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{where}: length changed"]
        return [d for i, (g, w) in enumerate(zip(got, want, strict=True)) for d in compare_json(g, w, f"{where}[{i}]")]
    if JSON_ARGEXTREMUM.search(where):
        return []
    if isinstance(want, float) or (isinstance(want, int) and isinstance(got, float) and not isinstance(want, bool)):
        bound = next((tol for path, tol in JSON_ABSOLUTE_TOLERANCE.items() if re.search(path, where)), None)
        bound = bound if bound is not None else 1e-9 * abs(want) + 1e-12
        ok = isinstance(got, (int, float)) and not isinstance(got, bool) and abs(got - want) <= bound
        return [] if ok else [f"{where}: {got!r}, was {want!r}"]
    if isinstance(want, str) and isinstance(got, str) and got != want and _same_sentence(got, want):
        return []  # a sentence (a verdict's reason): its numbers as printed lines' are compared
    return [] if got == want else [f"{where}: {got!r}, was {want!r}"]


def _same_sentence(got: str, want: str) -> bool:
    """The same words, and each number within one unit of its last printed digit, but where an extremum was reached."""
    words = [NUMBER.sub("#", _ARGEXTREMUM.sub("", text)) for text in (got, want)]
    return words[0] == words[1] and _holds(printed_numbers(want), printed_numbers(got))


# ---------------------------------------------------------------- printed numbers

#: A number not glued to a word (``link5_0``, ``ik1.npz``, ``mu1`` hold none).
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?!\w)")


def printed_numbers(line: str) -> list[tuple[float, float]]:
    """The numbers of a printed line, each with the unit of its last printed digit (``5.726e-06``: 1e-9),
    but for the times where an extremum was reached (:data:`_ARGEXTREMUM`)."""
    out = []
    for text in NUMBER.findall(_ARGEXTREMUM.sub("", line)):
        mantissa, _, exponent = text.lower().partition("e")
        decimals = len(mantissa.partition(".")[2])
        out.append((float(text), 10.0 ** (int(exponent or 0) - decimals)))
    return out


def _holds(want: list[tuple[float, float]], got: list[tuple[float, float]]) -> bool:
    """Every wanted number has its own got number within one unit of its last printed digit (or both are noise)."""
    free = list(got)
    for value, unit in want:
        for i, (g, _) in enumerate(free):
            if abs(g - value) <= unit * (1 + 1e-9) or max(abs(g), abs(value)) < PRINTED_NOISE_FLOOR:
                del free[i]
                break
        else:
            return False
    return True


def unmatched_lines(old_lines: Iterable[str], new_lines: list[str]) -> list[str]:
    """Old lines whose numbers no later new line holds (lines matched in order; each old number needs
    its own new number within one unit of the last digit printed)."""
    missing = []
    j = 0
    for old in old_lines:
        want = printed_numbers(old)
        for jj in range(j, len(new_lines)):
            if _holds(want, printed_numbers(new_lines[jj])):
                j = jj + 1
                break
        else:
            missing.append(old)
    return missing


# ---------------------------------------------------------------- running


Runner = Callable[[list[str], Path], tuple[int, str]]


def run_all(runner: Runner, only: Iterable[str] | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    """Run every command (or those named in ``only``, and what they need) with ``runner(argv, cwd) -> (status, stdout)``.

    Returns the record ({command: entry}) and the sampled arrays ({"command:file:array": rows}).
    """
    record: dict[str, Any] = {}
    samples: dict[str, np.ndarray] = {}
    wanted = set(only or COMMANDS)
    wanted |= {COMMANDS[n]["after"] for n in list(wanted) if n in COMMANDS and "after" in COMMANDS[n]}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        for name, cmd in COMMANDS.items():
            if name not in wanted:
                continue
            status, stdout = runner(cmd["argv"], cwd)
            files = {}
            for f in cmd["files"]:
                files[f], rows = record_file(cwd / f)
                samples.update({f"{name}:{f}:{k}": v for k, v in rows.items()})
            record[name] = {"argv": cmd["argv"], "status": status, "stdout": normalise(stdout), "files": files}
    return record, samples


def machine() -> dict[str, Any]:
    """What recorded the baseline: the CPU and the numerical stack (a bit-for-bit check holds only there)."""
    cpu = next((ln.split(":", 1)[1].strip() for ln in _cpuinfo() if ln.startswith("model name")), platform.processor())
    versions = {}
    for name in ("numpy", "scipy", "pin", "coal", "numba", "daqp"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"cpu": cpu, "machine": platform.machine(), "python": platform.python_version(), "packages": versions}


def _cpuinfo() -> list[str]:
    try:
        return Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return []


def _subprocess_runner(argv: list[str], cwd: Path) -> tuple[int, str]:
    proc = subprocess.run([sys.executable, "-m", "robosculpt", *argv], cwd=cwd, capture_output=True, text=True)
    return proc.returncode, proc.stdout


def samples_path(record_path: Path) -> Path:
    """Where the sampled arrays of a record live: ``X.json`` -> ``X_arrays.npz``."""
    return record_path.with_name(record_path.stem + "_arrays.npz")


def bitwise_differences(record: dict, want: dict) -> list[str]:
    """Arrays and outputs of ``record`` that are not bit for bit those of ``want`` (the developer's check)."""
    out = []
    for name, entry in record.items():
        old = want.get(name)
        if old is None:
            out.append(f"{name}: not in the record")
            continue
        if entry["status"] != old["status"]:
            out.append(f"{name}: exit status {entry['status']}, was {old['status']}")
        if entry["stdout"] != old["stdout"]:
            out.append(f"{name}: printed lines changed")
        for f, arrays in old["files"].items():
            got = entry["files"].get(f, {})
            if f.endswith(".json"):
                changed = [k for k, v in arrays.items() if got.get(k) != v]
            else:
                changed = [k for k, v in arrays.items() if k not in got or got[k]["sha256"] != v["sha256"]]
            out += [f"{name}: {f}: {k} not bit for bit" for k in changed]
    return out


def main() -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="these commands only (and what they need)")
    parser.add_argument("--out", type=Path, help="write the record here instead of tests/data/baseline.json")
    parser.add_argument("--check", action="store_true", help="rerun and compare bit for bit with the record; write nothing")
    parser.add_argument("--against", type=Path, help="with --check: the record to compare with (default: the tests' own)")
    args = parser.parse_args()
    unknown = sorted(set(args.only or ()) - set(COMMANDS))
    if unknown:
        parser.error(f"no such command: {', '.join(unknown)}")
    default = Path(__file__).resolve().parent.parent / "tests" / "data" / "baseline.json"
    record, samples = run_all(_subprocess_runner, args.only)
    if args.check:
        want = json.loads((args.against or default).read_text())
        if want.get(META, {}) != machine():
            print(f"note: the record was made with {want.get(META)}; this is {machine()}", file=sys.stderr)
        diffs = bitwise_differences(record, want)
        print("\n".join(diffs) if diffs else f"bit for bit: {len(record)} commands")
        return 1 if diffs else 0
    out = args.out or default
    if args.only and out.exists():
        fresh = set(record)
        old = json.loads(out.read_text())
        record = {name: record[name] if name in fresh else old[name] for name in COMMANDS}
        with np.load(samples_path(out)) as z:
            samples = {k: z[k] for k in z.files if k.split(":", 1)[0] not in fresh} | samples
    out.write_text(json.dumps({META: machine(), **record}, indent=1) + "\n")
    np.savez_compressed(samples_path(out), **samples)
    print(f"wrote {out} and {samples_path(out).name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
