"""Seeded fuzz test of the command line's contract for user input (the project's issue).

Every case writes its mutated inputs into a fresh folder and runs one command through
:func:`robosculpt.cli.main` with the folder as working directory. The inputs are the shipped
files, mutated: task files (from ``task1``), DH tables, URDFs, result files (from one short
``ik`` run per module), output locations and option values. The mutations are fixed lists plus
choices drawn from ``numpy.random.default_rng`` with the fixed seeds below, so every run sees the
same inputs, and every case has a readable id naming its command and input.

How a case runs: ``main(argv)`` is called in a forked copy of the test process (``os.fork``:
the same interpreter, modules and loaded IK kernels; no new interpreter, no exec). Not in
the test process itself, because native code can crash on user input (Pinocchio segfaults on
a URDF whose joints form a cycle), which would end the whole run instead of failing one case.
stdout and stderr are captured at the file-descriptor level, not with capsys, because native
libraries write to fd 2 directly (urdfdom's ``Error: ...`` lines), and the real command shows
those lines on its stderr too.

What every case must show (the contract):

1. ``main`` returns an int: no exception escapes. argparse ends a bad command line with
   ``SystemExit(2)`` after printing its one line (the console script makes that the exit status),
   so a ``SystemExit`` with an int code counts as that status.
2. No ``Traceback`` in stdout or stderr.
3. Status 2: stderr is exactly one line, starting ``robosculpt: error:``. Other statuses: every
   stderr line starts with ``robosculpt: `` (``note:``, ``warning:``, ``run stopped:``, a margin
   violation). A Python warning the real command would print on stderr counts as a stderr line, and
   log records reach stderr as in the real command (pytest's log capture is removed in the copy).
4. The status is 0, 2, 3 or 4 (0 done, 2 bad input, 3 IK stopped early, 4 safety margin
   violated), and one the case allows: garbage must give 2, not 0.
5. Status 0: every float array of each ``.npz`` the command wrote is finite, except the arrays
   in :data:`MAY_HOLD_INF`. Also checked for 3 and 4, whose files hold the kept samples only.
6. No hidden ``.*.tmp`` is left in the case's folder; with status 2 nothing new is left at the
   output path (no file; a created folder holds no file) and a file already there is unchanged.
7. The case finishes within :data:`TIMEOUT` seconds: ``SIGALRM`` raises :class:`CaseTimeout`,
   which ``main`` does not catch, so a hang (a FIFO opened for reading) fails naming the case
   and the line it hung at. Stuck in native code, the copy is killed a little later.

Some cases check more: the field or the bound named in the message (``needle``), a line on
stderr (an empty manipulability box), a fast refusal (the output location is checked before the
work starts), ``model`` loading the URDF that a successful ``dh2urdf`` or ``urdf edit`` wrote,
and no ``nan`` printed by a command that succeeded.

Guards: while a case runs, its address space is limited (:data:`MEMORY_HEADROOM` above the
process's size), so a missing bound ends in a ``MemoryError`` naming the case rather than in the
machine's OOM killer. When a case fails with the package's one-line "internal error" (a status
outside 0/2/3/4), it is rerun once with ``ROBOSCULPT_DEBUG=1`` so that the failure shows the
traceback and the robosculpt file:line where it was raised. The view and report cases start
meshcat servers and are marked ``subprocess``.
"""

from __future__ import annotations

import contextlib
import copy
import faulthandler
import hashlib
import io
import json
import logging
import math
import os
import re
import resource
import signal
import sys
import time
import traceback
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

from robosculpt._resources import default_table_path, default_urdf_path, preset_path
from robosculpt.cli import main

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# ---------------------------------------------------------------------------- settings
#: Seeds of the drawn mutations, one per input family (so that a new family moves no other).
SEED_TASK, SEED_DH, SEED_URDF, SEED_RESULT = 20240601, 20240602, 20240603, 20240604
#: Seconds a case may take (SIGALRM) before it counts as a hang: far beyond any case's cost (the slowest take
#: 8 s on an idle machine) so that a loaded machine (a plot took 21 s at a load of 9 on 2 cores) is no hang,
#: and far below a real one (an unbounded layer count ran past 300 s).
TIMEOUT = 60.0
#: Seconds after which a copy stuck in native code (deaf to SIGALRM) writes its stacks and ends (faulthandler),
#: and after which the test kills it (its process group) if even that did not happen.
STACKS_TIMEOUT, KILL_TIMEOUT = TIMEOUT + 5.0, TIMEOUT + 15.0
#: Address space a case may add to the process (bytes): a missing size bound raises MemoryError.
MEMORY_HEADROOM = 6 << 30
#: The exit statuses of the contract.
ALLOWED = frozenset({0, 2, 3, 4})
E2 = frozenset({2})
OK = frozenset({0})
#: Arrays that may hold inf in a written file, and why; every other float array must be finite.
MAY_HOLD_INF = {
    "condition": "sigma_max / sigma_min of J_aug is inf where sigma_min = 0 (Measures.condition)",
    "min_distance_": "min_distance_<group> is inf along a run for a pair group without pairs, e.g. arm_table "
    "without a table (distances_along; CollisionReport.summaries skips those groups)",
}
#: A message that states a bound.
BOUND = r"at most|fewer than|no more than|<=|≤|maximum|\bmax\b|bound|limit|too (many|large|long|fine|big)|in \["

# ---------------------------------------------------------------------------- base inputs
TASK1_TEXT = preset_path("task1").read_text()
#: Task 1 shortened to 1 s (801 samples at 800 Hz). Two turns instead of ten: ten turns in one
#: second outrun the IK's error bound (the run stops at t = 0.47 s with exit 3), two are tracked.
SHORT_TEXT = TASK1_TEXT.replace("duration = 60.0", "duration = 1.0").replace("turns = 10", "turns = 2")
TABLE_TEXT = default_table_path().read_text()
URDF_TEXT = default_urdf_path().read_text()
if "duration = 1.0" not in SHORT_TEXT or "turns = 2\n" not in SHORT_TEXT or "rate = 800.0" not in SHORT_TEXT:
    raise RuntimeError("task1.toml changed: the fuzz test's short task must be rebuilt")
#: Padding that makes a file of about 5 MB (above the 1 MiB bound of TOML files).
PAD_5MB = ("# " + "x" * 98 + "\n") * (5 * 1024 * 1024 // 101 + 1)


class CaseTimeout(BaseException):
    """Raised by SIGALRM in the case that runs too long (BaseException: main catches Exception only)."""


class _Fifo:
    def __repr__(self) -> str:
        return "FIFO"


class _Directory:
    def __repr__(self) -> str:
        return "DIRECTORY"


FIFO, DIRECTORY = _Fifo(), _Directory()


@dataclass(frozen=True)
class Sparse:
    """A file of ``size`` zero bytes that takes no disk space (tests size bounds)."""

    size: int


@dataclass(frozen=True)
class FromRun:
    """An input made from the module's base run: ``make(base)`` returns arrays (saved as .npz) or bytes."""

    make: Callable[[Base], dict[str, np.ndarray] | bytes]


@dataclass(frozen=True)
class Base:
    """The module's valid short run (``ik short.toml``) and task file, as files and arrays."""

    run_bytes: bytes
    arrays: dict[str, np.ndarray]
    task_bytes: bytes


@dataclass(frozen=True)
class Case:
    """One command line over some inputs, and what it must show beyond the contract."""

    argv: tuple[str, ...]
    inputs: tuple[tuple[str, Any], ...] = ()
    expect: frozenset[int] | None = None  # statuses allowed beyond ALLOWED's restriction; None: any of ALLOWED
    needle: str | None = None  # regex the status-2 line must match (case-insensitive)
    outputs: tuple[str, ...] = ()  # paths the command writes (file or folder), relative to the case folder
    npz: tuple[str, ...] = ()  # written .npz files whose float arrays must be finite
    then: tuple[str, ...] | None = None  # run after a 0 (must give 0 too), e.g. model on the URDF written
    max_seconds: float = TIMEOUT
    stderr_required: bool = False
    timeout: float = TIMEOUT  # SIGALRM after this many seconds (report --screenshot runs a whole report and Chromium)
    limit_memory: bool = True  # False where the command starts Chromium (its V8 reserves terabytes of address space)


def case(case_id: str, argv: list[str], *inputs: tuple[str, Any], marks: Any = (), **kw: Any) -> Any:
    return pytest.param(Case(tuple(argv), tuple(inputs), **kw), id=case_id, marks=marks)


# ---------------------------------------------------------------------------- TOML helpers
_DELETE = object()


def _edit(doc: dict, path: tuple, value: Any = _DELETE) -> dict:
    doc = copy.deepcopy(doc)
    node: Any = doc
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


def _get(doc: dict, path: tuple) -> Any:
    node: Any = doc
    for k in path:
        node = node[k]
    return node


def _dumps(doc: dict) -> str:
    return tomli_w.dumps(doc)


def _dotted(path: tuple) -> str:
    out = ""
    for k in path:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


#: Replacement values of a number, by label: a function of the old value.
BAD_NUMBERS: dict[str, Callable[[Any], Any]] = {
    "string": lambda v: "abc",
    "negative": lambda v: -v if v else -1.0,
    "zero": lambda v: type(v)(0) if isinstance(v, (int, float)) else 0.0,
    "nan": lambda v: math.nan,
    "inf": lambda v: math.inf,
    "-inf": lambda v: -math.inf,
    "1e300": lambda v: 1e300,
    "list": lambda v: [v],
    "table": lambda v: {"value": v},
    "bool": lambda v: True,
}
#: Labels whose value is never a number: always a mistake.
NOT_A_NUMBER = {"string", "nan", "inf", "-inf", "list", "table", "bool"}


def _truncations(text: str, rng: np.random.Generator, k: int) -> list[tuple[int, str]]:
    cuts = sorted({int(c) for c in rng.integers(len(text) // 20, len(text) - 5, size=k)})
    return [(c, text[:c]) for c in cuts]


# ---------------------------------------------------------------------------- task files
@dataclass(frozen=True)
class Mut:
    """A mutated input file: its label, name and content, and what a reader must answer."""

    label: str
    spec: Any  # str | bytes | FIFO | DIRECTORY | Sparse | FromRun | None (no file)
    expect: frozenset[int] | None
    name: str = "task.toml"
    ik_only: bool = False  # the [ik] table: checked by ik, not by task or placement
    needle: str | None = None


def _task_mutations() -> list[Mut]:
    rng = np.random.default_rng(SEED_TASK)
    doc = tomllib.loads(SHORT_TEXT)
    out: list[Mut] = []

    def add(label: str, new_doc: dict, expect: frozenset[int] | None, **kw: Any) -> None:
        out.append(Mut(label, _dumps(new_doc), expect, **kw))

    # numbers: each replaced by strings, signs, zero, NaN, inf, 1e300, lists, tables, booleans
    numbers = [
        (("cone", "origin", 0), "real"),
        (("cone", "rotation", 0, 1), "real"),
        (("cone", "section_radius"), "positive"),
        (("cone", "opening_radius"), "positive"),
        (("cone", "section_depth"), "positive"),
        (("cone", "clearance_margin"), "nonneg"),
        (("cone", "height"), "positive"),
        (("path", "turns"), "even"),
        (("path", "duration"), "size"),
        (("path", "rate"), "size"),
        (("orientation", "nominal_inclination"), "real"),
        (("ik", "gain_position"), "gain"),
        (("ik", "gain_orientation"), "gain"),
        (("ik", "gain_prismatic"), "gain"),
    ]
    for path, kind in numbers:
        old = _get(doc, path)
        for label, value in BAD_NUMBERS.items():
            if label in NOT_A_NUMBER:
                expect = E2
            elif label == "negative":
                expect = E2 if kind in ("positive", "nonneg", "even", "size", "gain") else None
            elif label == "zero":
                expect = E2 if kind in ("positive", "even", "size") else None
            else:  # 1e300: a size bound; r_s >= r_b; hbar_s > h_c
                expect = E2 if kind == "size" or path[-1] in ("section_radius", "section_depth") else None
            add(f"{_dotted(path)}={label}", _edit(doc, path, value(old)), expect, ik_only=path[0] == "ik")
    add("path.duration=rate=1e200", _edit(_edit(doc, ("path", "duration"), 1e200), ("path", "rate"), 1e200), E2)
    add("path.rate=1e12", _edit(doc, ("path", "rate"), 1e12), E2, needle=BOUND)
    # deleted keys and tables
    required = {("cone",), ("path",), ("cone", "origin"), ("cone", "rotation"), ("path", "duration"), ("path", "rate")}
    for path in [
        ("name",),
        ("cone",),
        ("path",),
        ("orientation",),
        ("ik",),
        *[("cone", k) for k in doc["cone"]],
        *[("path", k) for k in doc["path"]],
        *[("orientation", k) for k in doc["orientation"]],
        *[("ik", k) for k in doc["ik"]],
    ]:
        add(f"del-{_dotted(path)}", _edit(doc, path), E2 if path in required else None)
    # [ik] values besides the gains
    for label, value, expect in [
        ("rk45", "rk45", E2),
        ("empty", "", E2),
        ("number", 5, E2),
        ("accurate", "accurate", None),
        ("THESIS", "THESIS", None),
    ]:
        add(f"ik.integrator={label}", _edit(doc, ("ik", "integrator"), value), expect, ik_only=True)
    for label, value, expect in [
        ("seven-zeros", [0.0] * 7, None),
        ("two", [0.0, 0.0], E2),
        ("string", "x", E2),
        ("nan", [math.nan] * 7, E2),
        ("1e300", [1e300] * 7, None),
    ]:
        add(f"ik.initial_guess={label}", _edit(doc, ("ik", "initial_guess"), value), expect, ik_only=True)
    # unknown keys and tables (one drawn name, so that no list of names is the only thing refused)
    drawn = f"k{int(rng.integers(10**6))}"
    for path in [("colour",), ("cone", "colour"), ("path", "speed"), ("orientation", "spin"), ("ik", "damping"), (drawn,)]:
        add(f"unknown-{_dotted(path)}", _edit(doc, path, 1.0), E2)
    add("unknown-table-extra", _edit(doc, ("extra",), {"a": 1}), E2)
    # path kinds
    for label, value, expect in [
        ("zigzag", "zigzag", E2),
        ("empty", "", E2),
        ("number", 3, E2),
        ("Side_To_Side", "Side_To_Side", None),
        ("side to side", "side to side", E2),
        ("newline", "zig\nzag", E2),
        ("list", ["side_to_side"], E2),
        ("up_and_down", "up_and_down", None),
        ("spiral-with-turns", "spiral", E2),
        ("raster-with-turns", "raster", E2),
    ]:
        add(f"path.kind={label}", _edit(doc, ("path", "kind"), value), expect)
    spiral = _edit(_edit(doc, ("path", "kind"), "spiral"), ("path", "turns"))
    raster = _edit(_edit(doc, ("path", "kind"), "raster"), ("path", "turns"))
    add("path.kind=spiral", spiral, None)
    add("path.kind=raster", raster, None)
    add("spiral.radial_step=nan", _edit(spiral, ("path", "radial_step"), math.nan), E2)
    add("spiral.angular_step=string", _edit(spiral, ("path", "angular_step"), "x"), E2)
    add("raster.layers=0", _edit(raster, ("path", "layers"), 0), E2)
    add("raster.layers=2.5", _edit(raster, ("path", "layers"), 2.5), E2)
    add("raster.layers=string", _edit(raster, ("path", "layers"), "5"), E2)
    add("raster.step=nan", _edit(raster, ("path", "step"), math.nan), E2)
    # odd and odd-typed turns
    for label, value, expect in [
        ("1", 1, E2),
        ("3", 3, E2),
        ("11", 11, E2),
        ("2.5", 2.5, E2),
        ("-2", -2, E2),
        ("4.0", 4.0, None),
        ("string-10", "10", E2),
        ("int64-max", 2**63 - 1, None),
    ]:
        add(f"path.turns={label}", _edit(doc, ("path", "turns"), value), expect)
    # rotation lists with bad axes, and rotation matrices that are none
    rot = ("cone", "rotation")
    good = np.array([[0.0, -0.34202014, 0.93969262], [1.0, 0.0, 0.0], [0.0, 0.93969262, 0.34202014]])
    for label, value, expect in [
        ("axis-q", [["q", 1.0]], E2),
        ("axis-empty", [["", 1.0]], E2),
        ("axis-only", [["y"]], E2),
        ("angle-string", [["y", "a"]], E2),
        ("angle-bool", [["y", True]], E2),
        ("angle-nan", [["y", math.nan]], E2),
        ("angle-1e300", [["y", 1e300]], None),
        ("three-items", [["y", 1.0, 2.0]], E2),
        ("numbers-pair", [[1.0, 2.0]], E2),
        ("second-axis-w", [["y", 1.2], ["w", 0.3]], E2),
        ("axis-list", [[["y"], 1.0]], E2),
        ("string", "y", E2),
        ("empty-list", [], None),
        ("upper-case-axes", [["Y", 1.2217304763960306], ["Z", 1.5707963267948966]], None),
        ("matrix-scaled", np.diag([1.0, 1.0, 2.0]).tolist(), E2),
        ("matrix-reflection", np.diag([1.0, 1.0, -1.0]).tolist(), E2),
        ("matrix-zeros", np.zeros((3, 3)).tolist(), E2),
        ("matrix-2x2", np.eye(2).tolist(), E2),
        ("matrix-3x4", np.eye(3, 4).tolist(), E2),
        ("matrix-ragged", [[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]], E2),
        ("matrix-strings", [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]], E2),
        ("matrix-nan", [[math.nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], E2),
        ("matrix-sheared", (good + 0.05 * np.triu(np.ones((3, 3)), 1)).tolist(), E2),
        ("matrix-3x3x1", np.eye(3)[:, :, None].tolist(), E2),
        ("matrix-identity", np.eye(3).tolist(), None),
        ("matrix-task1", good.tolist(), None),
    ]:
        add(f"cone.rotation={label}", _edit(doc, rot, value), expect)
    add("cone.origin=two-numbers", _edit(doc, ("cone", "origin"), [0.1, 0.2]), E2)
    add("cone.origin=string", _edit(doc, ("cone", "origin"), "origin"), E2)
    # names
    for label, value, expect in [
        ("table", {"a": 1}, E2),
        ("list", ["a"], E2),
        ("number", 5, E2),
        ("newline", "t\nx", None),
        ("empty", "", None),
        ("long", "n" * 10000, None),
    ]:
        add(f"name={label}", _edit(doc, ("name",), value), expect)
    # text: truncated, garbage, encodings, special files
    for cut, text in _truncations(SHORT_TEXT, rng, 8):
        out.append(Mut(f"truncated-at-{cut}", text, None))
    for n in (16, 512, 4096):
        out.append(Mut(f"binary-{n}-bytes", b"\x00" + rng.bytes(n), E2))
    out += [
        Mut("text-then-NUL", SHORT_TEXT + "\x00", E2),
        Mut("text-then-garbage-line", SHORT_TEXT + "\n]]] not toml [[[\n", E2),
        Mut("duplicate-table-cone", SHORT_TEXT + "\n[cone]\nheight = 0.07\n", E2),
        Mut("duplicate-key", SHORT_TEXT.replace("turns = 2\n", "turns = 2\nturns = 4\n"), E2),
        Mut("utf16", SHORT_TEXT.encode("utf-16"), E2),
        Mut("latin1-name", SHORT_TEXT.replace('name = "task1"', 'name = "t\u00e4sk"').encode("latin-1"), E2),
        Mut("utf8-bom", b"\xef\xbb\xbf" + SHORT_TEXT.encode(), None),
        Mut("crlf", SHORT_TEXT.replace("\n", "\r\n").encode(), None),
        Mut("whitespace-only", " \n\t\n", E2),
        Mut("comments-only", "# nothing\n# here\n", E2),
        Mut("empty-file", "", E2),
        Mut("5MB-file", SHORT_TEXT + PAD_5MB, E2, needle=BOUND),
        Mut("2GiB-sparse-file", Sparse(2 << 30), E2, needle=BOUND),
        Mut("npz-as-task", FromRun(lambda b: b.run_bytes), E2, name="task.npz"),
        Mut("npz-named-toml", FromRun(lambda b: b.run_bytes), E2),
        Mut("urdf-as-task", URDF_TEXT, E2),
        Mut("dh-table-as-task", TABLE_TEXT, E2),
        Mut("directory", DIRECTORY, E2),
        Mut("fifo", FIFO, E2),
        Mut("nonexistent", None, E2),
        Mut("nonexistent-newline-name", None, E2, name="no\nsuch.toml"),
    ]
    return out


TASK_MUTATIONS = _task_mutations()
#: Always run through ik and placement too: the file kinds.
_FILE_KINDS = {"fifo", "directory", "npz-as-task", "5MB-file", "empty-file", "binary-16-bytes", "nonexistent", "utf16"}


def _task_cases() -> list[Any]:
    rng = np.random.default_rng(SEED_TASK + 1)
    cases = []
    for m in TASK_MUTATIONS:
        inputs = ((m.name, m.spec),) if m.spec is not None else ()
        cases.append(
            case(
                f"task:{m.label}",
                ["task", m.name, "-o", "out.npz"],
                *inputs,
                expect=None if m.ik_only else m.expect,
                needle=m.needle,
                outputs=("out.npz",),
                npz=("out.npz",),
            )
        )
    others = [i for i, m in enumerate(TASK_MUTATIONS) if not m.ik_only and m.label not in _FILE_KINDS]
    ik_pick = {int(i) for i in rng.choice(others, size=36, replace=False)}
    placement_pick = {int(i) for i in rng.choice(others, size=14, replace=False)}
    for i, m in enumerate(TASK_MUTATIONS):
        inputs = ((m.name, m.spec),) if m.spec is not None else ()
        if m.ik_only or m.label in _FILE_KINDS or i in ik_pick:
            cases.append(
                case(
                    f"ik:{m.label}",
                    ["ik", m.name, "-o", "out.npz", "--quiet"],
                    *inputs,
                    expect=m.expect,
                    needle=m.needle,
                    outputs=("out.npz",),
                    npz=("out.npz",),
                )
            )
        if m.label in _FILE_KINDS or i in placement_pick:
            cases.append(
                case(
                    f"placement:{m.label}",
                    ["placement", "--task", m.name, "-o", "p.npz"],
                    *inputs,
                    expect=None if m.ik_only else m.expect,
                    needle=m.needle,
                    outputs=("p.npz",),
                    npz=("p.npz",),
                )
            )
    return cases


# ---------------------------------------------------------------------------- DH tables
def _table_with_joints(n: int) -> dict:
    doc = tomllib.loads(TABLE_TEXT)
    doc["joint"] = [
        {
            "name": f"joint{i + 1}",
            "type": "revolute",
            "theta": 0.0,
            "d": 0.01,
            "a": 0.0,
            "alpha": (math.pi / 2) * (-1) ** i,
            "lower": -math.pi,
            "upper": math.pi,
        }
        for i in range(n)
    ]
    return doc


def _dh_mutations() -> list[Mut]:
    rng = np.random.default_rng(SEED_DH)
    doc = tomllib.loads(TABLE_TEXT)
    out: list[Mut] = []

    def add(label: str, new_doc: dict, expect: frozenset[int] | None, **kw: Any) -> None:
        out.append(Mut(label, _dumps(new_doc), expect, name="table.toml", **kw))

    def joint() -> int:
        return int(rng.integers(0, len(doc["joint"])))

    # missing fields
    for key in ("name", "type", "theta", "d", "a", "alpha", "lower", "upper"):
        i = joint()
        add(f"del-joint[{i}].{key}", _edit(doc, ("joint", i, key)), None if key in ("name", "theta") else E2)
    # values of the numeric fields
    for key in ("theta", "d", "a", "alpha", "lower", "upper"):
        i = joint()
        row = doc["joint"][i]
        for label, value in BAD_NUMBERS.items():
            v = value(row[key])
            if label in NOT_A_NUMBER:
                expect = E2
            elif key in ("lower", "upper"):
                lo, hi = (v, row["upper"]) if key == "lower" else (row["lower"], v)
                expect = None if lo < hi else E2
            else:
                expect = None
            add(f"joint[{i}].{key}={label}", _edit(doc, ("joint", i, key), v), expect)
    for i in (2, 6):
        lo = doc["joint"][i]["lower"]
        hi = doc["joint"][i]["upper"]
        add(f"joint[{i}].lower=upper", _edit(doc, ("joint", i, "lower"), hi), E2)
        add(f"joint[{i}].lower>upper", _edit(_edit(doc, ("joint", i, "lower"), hi), ("joint", i, "upper"), lo), E2)
    # conventions
    for label, value, expect in [
        ("craig", "craig", E2),
        ("empty", "", E2),
        ("number", 5, E2),
        ("list", ["standard"], E2),
        ("Standard", "Standard", None),
        ("modified", "modified", None),
    ]:
        add(f"convention={label}", _edit(doc, ("convention",), value), expect)
    add("del-convention", _edit(doc, ("convention",)), None)
    # joints: none, too many, not rows
    add("joint=[]", _edit(doc, ("joint",), []), E2)
    add("del-joint", _edit(doc, ("joint",)), E2)
    add("joint=string", _edit(doc, ("joint",), "x"), E2)
    add("joint=numbers", _edit(doc, ("joint",), [1, 2]), E2)
    add("joint=table", _edit(doc, ("joint",), {"name": "j"}), E2)
    add("joint[0]=string", _edit(doc, ("joint", 0), "x"), E2)
    add("60-joints", _table_with_joints(60), E2, needle=r"\b50\b")
    add("51-joints", _table_with_joints(51), E2, needle=r"\b50\b")
    add("50-joints", _table_with_joints(50), None)
    add("1-joint", _table_with_joints(1), None)
    # names: duplicates, clashes with the generated URDF's links and joints, odd ones
    add("duplicate-name", _edit(doc, ("joint", 1, "name"), doc["joint"][0]["name"]), E2)
    for name in ("tool", "base_link", "frame3", "world", "universe", "link2", "base_fixed", "tool_fixed", "frame3_fixed"):
        add(f"name-clash-{name}", _edit(doc, ("joint", joint(), "name"), name), E2)
    for label, value, expect in [
        ("empty", "", E2),
        ("number", 5, E2),
        ("list", ["a"], E2),
        ("quote", 'j"q', None),
        ("lt", "j<q", None),
        ("amp", "j&q", None),
        ("space", "a b", None),
        ("newline", "a\nb", None),
        ("umlaut", "gel\u00e4nk", None),
        ("long", "x" * 300, None),
    ]:
        add(f"joint[3].name={label}", _edit(doc, ("joint", 3, "name"), value), expect)
    # types and flags
    for label, value, expect in [
        ("screw", "screw", E2),
        ("continuous", "continuous", E2),
        ("fixed", "fixed", E2),
        ("number", 1, E2),
        ("empty", "", E2),
        ("REVOLUTE", "REVOLUTE", None),
    ]:
        add(f"joint[2].type={label}", _edit(doc, ("joint", 2, "type"), value), expect)
    add("joint[1].flip=yes", _edit(doc, ("joint", 1, "flip"), "yes"), E2)
    add("joint[1].flip=1", _edit(doc, ("joint", 1, "flip"), 1), E2)
    add("joint[1].flip=true", _edit(doc, ("joint", 1, "flip"), True), None)
    add("joint[1].continuous=yes", _edit(doc, ("joint", 1, "continuous"), "yes"), E2)
    add("joint[1].continuous-with-limits", _edit(doc, ("joint", 1, "continuous"), True), E2)
    no_limits = _edit(_edit(doc, ("joint", 1, "lower")), ("joint", 1, "upper"))
    add("joint[1].continuous", _edit(no_limits, ("joint", 1, "continuous"), True), None)
    no_limits7 = _edit(_edit(doc, ("joint", 6, "lower")), ("joint", 6, "upper"))
    add("joint[6].prismatic-continuous", _edit(no_limits7, ("joint", 6, "continuous"), True), E2)
    # base and tool placements
    for label, path, value, expect in [
        ("base.xyz=two", ("base", "xyz"), [0.0, 0.0], E2),
        ("base.xyz=strings", ("base", "xyz"), ["a", 0.0, 0.0], E2),
        ("base.xyz=nan", ("base", "xyz"), [math.nan, 0.0, 0.0], E2),
        ("base.xyz=1e300", ("base", "xyz"), [1e300, 0.0, 0.0], None),
        ("base=number", ("base",), 5, E2),
        ("base.scale", ("base", "scale"), 1.0, E2),
        ("tool.rpy=inf", ("tool", "rpy"), [math.inf, 0.0, 0.0], E2),
        ("tool.rpy=1e300", ("tool", "rpy"), [1e300, 0.0, 0.0], None),
        ("tool=list", ("tool",), [1.0], E2),
    ]:
        add(label, _edit(doc, path, value), expect)
    # unknown keys, robot names
    add("unknown-colour", _edit(doc, ("colour",), "red"), E2)
    add("unknown-joint[4].mass", _edit(doc, ("joint", 4, "mass"), 1.0), E2)
    add("name=table", _edit(doc, ("name",), {"a": 1}), E2)
    add("name=number", _edit(doc, ("name",), 5), E2)
    add("name=xml-specials", _edit(doc, ("name",), 'r"<&>'), None)
    add("name=empty", _edit(doc, ("name",), ""), None)
    # text and special files
    for cut, text in _truncations(TABLE_TEXT, rng, 6):
        out.append(Mut(f"truncated-at-{cut}", text, None, name="table.toml"))
    out += [
        Mut("binary-64-bytes", b"\x00" + rng.bytes(64), E2, name="table.toml"),
        Mut("binary-4096-bytes", b"\x00" + rng.bytes(4096), E2, name="table.toml"),
        Mut("utf16", TABLE_TEXT.encode("utf-16"), E2, name="table.toml"),
        Mut("empty-file", "", E2, name="table.toml"),
        Mut("5MB-file", TABLE_TEXT + PAD_5MB, E2, name="table.toml", needle=BOUND),
        Mut("urdf-as-table", URDF_TEXT, E2, name="table.toml"),
        Mut("task-as-table", SHORT_TEXT, E2, name="table.toml"),
        Mut("npz-as-table", FromRun(lambda b: b.run_bytes), E2, name="table.toml"),
        Mut("directory", DIRECTORY, E2, name="table.toml"),
        Mut("fifo", FIFO, E2, name="table.toml"),
        Mut("nonexistent", None, E2, name="table.toml"),
    ]
    return out


def _dh_cases() -> list[Any]:
    cases = []
    for m in _dh_mutations():
        inputs = ((m.name, m.spec),) if m.spec is not None else ()
        cases.append(
            case(
                f"dh2urdf:{m.label}",
                ["dh2urdf", m.name, "-o", "out.urdf"],
                *inputs,
                expect=m.expect,
                needle=m.needle,
                outputs=("out.urdf",),
                then=("model", "--urdf", "out.urdf"),
            )
        )
    return cases


# ---------------------------------------------------------------------------- URDFs
_URDF_HEAD = URDF_TEXT[: URDF_TEXT.index("<robot")]


def _urdf(mutate: Callable[[ET.Element], None]) -> str:
    root = ET.fromstring(URDF_TEXT, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    mutate(root)
    return _URDF_HEAD + ET.tostring(root, encoding="unicode") + "\n"


def _joint(root: ET.Element, name: str) -> ET.Element:
    found = root.find(f"./joint[@name='{name}']")
    assert found is not None, name
    return found


def _link(root: ET.Element, name: str) -> ET.Element:
    found = root.find(f"./link[@name='{name}']")
    assert found is not None, name
    return found


def _set(joint: str, child: str | None, attr: str, value: str) -> Callable[[ET.Element], None]:
    def f(root: ET.Element) -> None:
        el = _joint(root, joint)
        target = el if child is None else el.find(child)
        assert target is not None
        target.set(attr, value)

    return f


def _drop(joint: str, child: str) -> Callable[[ET.Element], None]:
    def f(root: ET.Element) -> None:
        el = _joint(root, joint)
        sub = el.find(child)
        assert sub is not None
        el.remove(sub)

    return f


def _seq(*fs: Callable[[ET.Element], None]) -> Callable[[ET.Element], None]:
    def f(root: ET.Element) -> None:
        for g in fs:
            g(root)

    return f


def _remove_tool(keep_joint: bool) -> Callable[[ET.Element], None]:
    def f(root: ET.Element) -> None:
        root.remove(_link(root, "tool"))
        if not keep_joint:
            root.remove(_joint(root, "tool_fixed"))

    return f


def _append(xml: str) -> Callable[[ET.Element], None]:
    return lambda root: root.append(ET.fromstring(xml))


def _duplicate_link(root: ET.Element) -> None:
    root.append(copy.deepcopy(_link(root, "link3")))


def _duplicate_joint(root: ET.Element) -> None:
    root.append(copy.deepcopy(_joint(root, "joint3")))


def _rename_tool(root: ET.Element) -> None:
    _link(root, "tool").set("name", "tip")
    child = _joint(root, "tool_fixed").find("child")
    assert child is not None
    child.set("link", "tip")


def _mesh_collision(root: ET.Element) -> None:
    geometry = _link(root, "link3").find("collision/geometry")
    assert geometry is not None
    for sub in list(geometry):
        geometry.remove(sub)
    ET.SubElement(geometry, "mesh", filename="package://nosuch/meshes/link3.stl")


def _rename_root(root: ET.Element) -> None:
    root.tag = "robut"


def _urdf_mutations() -> list[Mut]:
    rng = np.random.default_rng(SEED_URDF)
    k = int(rng.integers(1, 7))  # a revolute joint, drawn
    j = f"joint{k}"
    out: list[Mut] = []

    def add(label: str, mutate: Callable[[ET.Element], None], expect: frozenset[int] | None) -> None:
        out.append(Mut(label, _urdf(mutate), expect, name="robot.urdf"))

    add(f"{j}-limit-deleted", _drop(j, "limit"), None)
    add("joint7-limit-deleted", _drop("joint7", "limit"), None)
    add(f"{j}-limit-lower=abc", _set(j, "limit", "lower", "abc"), E2)
    add(f"{j}-limit-lower=nan", _set(j, "limit", "lower", "nan"), E2)
    add(f"{j}-limit-upper=inf", _set(j, "limit", "upper", "inf"), E2)
    add(f"{j}-limit-lower>upper", _seq(_set(j, "limit", "lower", "1"), _set(j, "limit", "upper", "-1")), E2)
    add(f"{j}-limit-velocity=abc", _set(j, "limit", "velocity", "abc"), E2)
    add(f"{j}-limit-effort=-1", _set(j, "limit", "effort", "-1"), None)
    add("joint3-origin-xyz=abc", _set("joint3", "origin", "xyz", "a b c"), E2)
    add("joint3-origin-xyz=two-numbers", _set("joint3", "origin", "xyz", "0 0"), E2)
    add("joint3-origin-xyz=nan", _set("joint3", "origin", "xyz", "nan 0 0"), E2)
    add("joint3-origin-xyz=commas", _set("joint3", "origin", "xyz", "0,0,0.075"), E2)
    add("joint3-origin-xyz=1e300", _set("joint3", "origin", "xyz", "1e300 0 0"), None)
    add("joint3-origin-rpy=xyz", _set("joint3", "origin", "rpy", "x y z"), E2)
    add("joint3-origin-deleted", _drop("joint3", "origin"), None)
    for label, value, expect in [
        ("screw", "screw", E2),
        ("empty", "", E2),
        ("continuous", "continuous", None),
        ("floating", "floating", None),
        ("planar", "planar", None),
        ("fixed", "fixed", None),
        ("prismatic", "prismatic", None),
    ]:
        add(f"{j}-type={label}", _set(j, None, "type", value), expect)
    add(f"{j}-continuous-no-limit", _seq(_set(j, None, "type", "continuous"), _drop(j, "limit")), None)
    add(f"{j}-floating-no-limit", _seq(_set(j, None, "type", "floating"), _drop(j, "limit"), _drop(j, "axis")), None)
    add(f"{j}-axis=zero", _set(j, "axis", "xyz", "0 0 0"), None)
    add(f"{j}-axis=two-numbers", _set(j, "axis", "xyz", "1 0"), E2)
    add(f"{j}-axis=nan", _set(j, "axis", "xyz", "nan 0 1"), E2)
    add("tool-link-and-joint-removed", _remove_tool(keep_joint=False), None)
    add("tool-link-removed", _remove_tool(keep_joint=True), E2)
    add("tool-link-renamed", _rename_tool, None)
    add("duplicate-link", _duplicate_link, E2)
    add("duplicate-joint", _duplicate_joint, E2)
    add(
        "joint-unknown-parent",
        _append('<joint name="extra" type="fixed"><parent link="nosuch"/><child link="frame0"/></joint>'),
        E2,
    )
    add(
        "cycle",
        _append('<joint name="back" type="fixed"><parent link="link7"/><child link="base_link"/></joint>'),
        E2,
    )
    add("second-root-link", _append('<link name="orphan"/>'), E2)
    add("mesh-collision-missing-file", _mesh_collision, None)
    add(
        "mimic-joint",
        lambda root: _joint(root, "joint4").append(ET.fromstring('<mimic joint="joint3" multiplier="1" offset="0"/>')),
        None,
    )
    add("root-element-robut", _rename_root, E2)
    add("robot-name-removed", lambda root: root.attrib.pop("name"), None)
    for cut, text in _truncations(URDF_TEXT, rng, 6):
        out.append(Mut(f"truncated-at-{cut}", text, E2, name="robot.urdf"))
    out += [
        Mut("unclosed-tag", URDF_TEXT.replace("<axis xyz", "<axis <xyz", 1), E2, name="robot.urdf"),
        Mut("undefined-entity", URDF_TEXT.replace('name="joint3"', 'name="&joint3;"'), E2, name="robot.urdf"),
        Mut("garbage-after-robot", URDF_TEXT + "<robot name='second'/>\n", E2, name="robot.urdf"),
        Mut("binary-512-bytes", b"\x00" + rng.bytes(512), E2, name="robot.urdf"),
        Mut("empty-file", "", E2, name="robot.urdf"),
        Mut("utf16", URDF_TEXT.encode("utf-16"), None, name="robot.urdf"),
        Mut("65MiB-sparse-file", Sparse(65 << 20), E2, name="robot.urdf", needle=BOUND),
        Mut("dh-table-as-urdf", TABLE_TEXT, E2, name="robot.urdf"),
        Mut("npz-as-urdf", FromRun(lambda b: b.run_bytes), E2, name="robot.urdf"),
        Mut("directory", DIRECTORY, E2, name="robot.urdf"),
        Mut("fifo", FIFO, E2, name="robot.urdf"),
        Mut("nonexistent", None, E2, name="robot.urdf"),
    ]
    return out


_URDF_MUST_IK = {"fifo", "directory", "empty-file", "tool-link-and-joint-removed", "joint7-limit-deleted", "tool-link-renamed"}


def _urdf_cases() -> list[Any]:
    rng = np.random.default_rng(SEED_URDF + 1)
    muts = _urdf_mutations()
    pick = {int(i) for i in rng.choice(len(muts), size=14, replace=False)}
    cases = []
    for i, m in enumerate(muts):
        inputs = ((m.name, m.spec),) if m.spec is not None else ()
        common: dict[str, Any] = {"expect": m.expect, "needle": m.needle}
        cases.append(case(f"model:{m.label}", ["model", "--urdf", m.name], *inputs, **common))
        cases.append(
            case(
                f"urdf-edit:{m.label}",
                ["urdf", "edit", m.name, "--joint", "joint3", "--xyz", "0", "0.1", "0", "-o", "e.urdf"],
                *inputs,
                outputs=("e.urdf",),
                then=("model", "--urdf", "e.urdf"),
                **common,
            )
        )
        if i in pick or m.label in _URDF_MUST_IK:
            cases.append(
                case(
                    f"ik:urdf-{m.label}",
                    ["ik", "short.toml", "--urdf", m.name, "-o", "out.npz", "--quiet"],
                    *inputs,
                    ("short.toml", SHORT_TEXT),
                    outputs=("out.npz",),
                    npz=("out.npz",),
                    **common,
                )
            )
    return cases


# ---------------------------------------------------------------------------- result files
#: Arrays each reader uses (a mutation of another array may be ignored by that reader).
USES = {
    "collisions": {"t", "q", "cone_origin", "cone_rotation", "cone_dims"},
    "plot": {"t", "q", "qdot", "qddot", "err_pos", "err_ori", "sigma", "manipulability", "p", "R"}
    | {"task_t", "theta", "phi", "alpha", "q7", "cone_origin", "cone_rotation", "cone_dims"},
    "view": {"t", "q", "p", "R", "cone_origin", "cone_rotation", "cone_dims", "err_pos", "err_ori"},
}
#: Arrays without which each reader cannot work.
NEEDS = {
    "collisions": {"t", "q"},
    "plot": USES["plot"] - {"task_t"},
    "view": {"t", "q"},
}
#: Arrays whose integer version is no longer valid (times repeat, rotations and sizes truncate to 0).
_INT_BREAKS = {"t", "task_t", "R", "cone_rotation", "cone_dims"}


def _with(name: str, f: Callable[[np.ndarray], np.ndarray | None]) -> Callable[[Base], dict[str, np.ndarray]]:
    def make(base: Base) -> dict[str, np.ndarray]:
        arrays = dict(base.arrays)
        new = f(arrays[name])
        if new is None:
            del arrays[name]
        else:
            arrays[name] = new
        return arrays

    return make


def _row_set(row: int, value: float) -> Callable[[np.ndarray], np.ndarray]:
    def f(a: np.ndarray) -> np.ndarray:
        a = a.astype(float, copy=True)
        if a.ndim == 0:
            return np.array(value)
        a[min(row, a.shape[0] - 1)] = value
        return a

    return f


def _reshaped(a: np.ndarray) -> np.ndarray:
    if a.ndim == 0:
        return np.array([a, a])
    if a.ndim == 1:
        return a[:, None]
    if a.ndim == 2:
        return a[:, :-1]
    return a.reshape(a.shape[0], -1)


ARRAY_MUTATIONS: dict[str, Callable[[int], Callable[[np.ndarray], np.ndarray | None]]] = {
    "nan-row": lambda row: _row_set(row, math.nan),
    "inf-row": lambda row: _row_set(row, math.inf),
    "wrong-shape": lambda row: _reshaped,
    "strings": lambda row: lambda a: a.astype(str),
    "ints": lambda row: lambda a: a.astype(np.int64),
    "dropped": lambda row: lambda a: None,
}


def _array_expect(command: str, name: str, kind: str) -> frozenset[int] | None:
    if kind == "dropped":
        return E2 if name in NEEDS[command] else None
    if name not in USES[command]:
        return None
    if kind == "ints":
        return E2 if name in _INT_BREAKS else None
    return E2


def _per_sample(base: Base, f: Callable[[np.ndarray], np.ndarray]) -> dict[str, np.ndarray]:
    """Apply ``f`` to every array with one row per run sample (and to the task's, sampled alike)."""
    n = base.arrays["t"].shape[0]
    return {k: (f(a) if a.ndim and a.shape[0] == n else a) for k, a in base.arrays.items()}


def _swap(row: int) -> Callable[[np.ndarray], np.ndarray]:
    def f(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        i = min(row, a.shape[0] - 2)
        a[[i, i + 1]] = a[[i + 1, i]]
        return a

    return f


def _repeat(row: int) -> Callable[[np.ndarray], np.ndarray]:
    def f(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        i = min(row, a.shape[0] - 2)
        a[i + 1] = a[i]
        return a

    return f


def _set_array(name: str, value: Any) -> Callable[[Base], dict[str, np.ndarray]]:
    def make(base: Base) -> dict[str, np.ndarray]:
        return {**base.arrays, name: np.asarray(value)}

    return make


def _object_array(base: Base) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **base.arrays, extra=np.array([{"a": 1}], dtype=object))
    return buf.getvalue()


def _zip_with_text(base: Base) -> bytes:
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("t.npy", "not an array")
        z.writestr("q.npy", b"\x93NUMPY garbage")
    return buf.getvalue()


def _structural_mutations(rng: np.random.Generator) -> list[tuple[str, Any, dict[str, frozenset[int] | None]]]:
    """(label, FromRun, expectation per reader) of mutations of the run as a whole."""
    row = int(rng.integers(1, 790))
    e2 = {"collisions": E2, "plot": E2, "view": E2}
    anyone: dict[str, frozenset[int] | None] = {"collisions": None, "plot": None, "view": None}
    out: list[tuple[str, Any, dict[str, frozenset[int] | None]]] = [
        ("t-reversed", _with("t", lambda a: a[::-1].copy()), e2),
        (f"t-rows-{row}-{row + 1}-swapped", _with("t", _swap(row)), e2),
        (f"t-row-{row + 1}-repeated", _with("t", _repeat(row)), e2),
        ("t-constant", _with("t", lambda a: np.zeros_like(a)), e2),
        ("t-truncated", _with("t", lambda a: a[:-5]), e2),
        ("t-longer", _with("t", lambda a: np.r_[a, a[-1] + 1.0]), e2),
        ("q-truncated", _with("q", lambda a: a[:-5]), e2),
        ("q-6-columns", _with("q", lambda a: a[:, :6]), e2),
        ("q-8-columns", _with("q", lambda a: np.c_[a, a[:, :1]]), e2),
        ("q-flat", _with("q", lambda a: a.ravel()), e2),
        ("q-3d", _with("q", lambda a: a[:, :, None]), e2),
        ("q-complex", _with("q", lambda a: a.astype(complex)), e2),
        ("q-bool", _with("q", lambda a: a > 0), e2),
        ("q-float32", _with("q", lambda a: a.astype(np.float32)), anyone),
        ("q-times-100", _with("q", lambda a: a * 100.0), anyone),
        ("q-1e300", _with("q", lambda a: np.full_like(a, 1e300)), anyone),
        ("zero-samples", FromRun(lambda b: _per_sample(b, lambda a: a[:0])), e2),
        ("one-sample", FromRun(lambda b: _per_sample(b, lambda a: a[:1])), anyone),
        ("extra-garbage-array", FromRun(lambda b: {**b.arrays, "zzz_garbage": rng_bytes_array}), anyone),
        ("pickled-object-array", FromRun(_object_array), e2),
        ("result_kind=map", FromRun(_set_array("result_kind", "map")), {**anyone, "plot": E2}),
        ("result_kind=bogus", FromRun(_set_array("result_kind", "bogus")), {**anyone, "plot": E2}),
        ("result_kind=number", FromRun(_set_array("result_kind", 7)), {**anyone, "plot": E2}),
        ("result_kind-dropped", _with("result_kind", lambda a: None), anyone),
        ("robot_urdf=garbage", FromRun(_set_array("robot_urdf", "<robot name='x'><link")), {**e2, "plot": None}),
        ("robot_urdf=empty", FromRun(_set_array("robot_urdf", "")), {**e2, "plot": None}),
        ("robot_tool_frame=nosuch", FromRun(_set_array("robot_tool_frame", "nosuch")), {**e2, "plot": None}),
        ("robot_sha256=zeros", FromRun(_set_array("robot_sha256", "0" * 64)), anyone),
        ("robot_urdf-dropped", _with("robot_urdf", lambda a: None), anyone),
    ]
    for cut in sorted({int(c) for c in rng.integers(100, 40000, size=4)}):
        out.append((f"file-truncated-at-{cut}", FromRun(lambda b, c=cut: b.run_bytes[:c]), e2))
    out += [
        ("file-zero-length", b"", e2),
        ("file-garbage-bytes", b"PK\x03\x04" + rng.bytes(2000), e2),
        ("file-text", "t = [0, 1]\n", e2),
        ("file-pkzip-text-members", FromRun(_zip_with_text), e2),
        ("file-task-npz", FromRun(lambda b: b.task_bytes), {**e2, "plot": None}),
        ("file-9GiB-sparse", Sparse(9 << 30), e2),
        ("file-directory", DIRECTORY, e2),
        ("file-fifo", FIFO, e2),
        ("file-nonexistent", None, e2),
    ]
    return [(label, FromRun(spec) if callable(spec) else spec, expect) for label, spec, expect in out]


rng_bytes_array = np.frombuffer(np.random.default_rng(SEED_RESULT + 9).bytes(256), dtype=np.uint8)


def _result_cases() -> list[Any]:
    rng = np.random.default_rng(SEED_RESULT)
    names = [
        "t",
        "q",
        "qdot",
        "qddot",
        "err_pos",
        "err_ori",
        "sigma",
        "manipulability",
        "condition",
        "p",
        "R",
        "task_t",
        "cone_origin",
        "cone_rotation",
        "cone_dims",
        "q0",
        "gains",
        "theta",
        "q7",
    ]
    array_muts = []
    for name in names:
        for kind, make in ARRAY_MUTATIONS.items():
            row = int(rng.integers(0, 800))
            label = f"{name}:{kind}" + (f"-{row}" if kind.endswith("row") else "")
            array_muts.append((label, name, kind, FromRun(_with(name, make(row)))))
    structural = _structural_mutations(rng)
    cases = []
    # collisions: every mutation of what it reads, a drawn sample of the rest, every structural one
    others = [i for i, (_, name, _, _) in enumerate(array_muts) if name not in USES["collisions"]]
    drawn = {int(i) for i in rng.choice(others, size=12, replace=False)}
    for i, (label, name, kind, spec) in enumerate(array_muts):
        if name in USES["collisions"] or i in drawn:
            cases.append(
                case(
                    f"collisions:{label}",
                    ["collisions", "run.npz", "--stride", "8"],
                    ("run.npz", spec),
                    expect=_array_expect("collisions", name, kind),
                )
            )
    for label, spec, expect in structural:
        inputs = (("run.npz", spec),) if spec is not None else ()
        needle = BOUND if "sparse" in label else None
        cases.append(
            case(
                f"collisions:{label}",
                ["collisions", "run.npz", "--stride", "8"],
                *inputs,
                expect=expect["collisions"],
                needle=needle,
            )
        )
    # plot: the unmodified run, a drawn sample of the mutations (plots are the costly reader)
    cases.append(
        case("plot:run-unmodified", ["plot", "run.npz", "-o", "figs"], ("run.npz", FromRun(lambda b: b.run_bytes)), expect=OK)
    )
    plot_arrays = [i for i, (_, name, _, _) in enumerate(array_muts) if name in USES["plot"]]
    for i in sorted(int(i) for i in rng.choice(plot_arrays, size=14, replace=False)):
        label, name, kind, spec = array_muts[i]
        cases.append(
            case(
                f"plot:{label}",
                ["plot", "run.npz", "-o", "figs"],
                ("run.npz", spec),
                expect=_array_expect("plot", name, kind),
                outputs=("figs",),
            )
        )
    for j in sorted(int(i) for i in rng.choice(len(structural), size=12, replace=False)):
        label, spec, expect = structural[j]
        inputs = (("run.npz", spec),) if spec is not None else ()
        cases.append(case(f"plot:{label}", ["plot", "run.npz", "-o", "figs"], *inputs, expect=expect["plot"], outputs=("figs",)))
    return cases


# ---------------------------------------------------------------------------- output locations
def _run_input() -> tuple[str, Any]:
    return ("run.npz", FromRun(lambda b: b.run_bytes))


def _output_cases() -> list[Any]:
    short = ("short.toml", SHORT_TEXT)
    table = ("table.toml", TABLE_TEXT)
    urdf = ("robot.urdf", URDF_TEXT)
    d = ("existing_dir", DIRECTORY)
    f = ("afile", "not a folder\n")
    long_name = "x" * 300 + ".npz"
    out = "output|folder|director"
    cases = [
        case("task:task1-into-missing-folder", ["task", "task1", "-o", "nodir/out.npz"], expect=E2, needle=out),
        case("task:task1-onto-existing-dir", ["task", "task1", "-o", "existing_dir"], d, expect=E2, outputs=("existing_dir",)),
        case(
            "task:task1-onto-existing-dir-slash",
            ["task", "task1", "-o", "existing_dir/"],
            d,
            expect=E2,
            outputs=("existing_dir",),
        ),
        case("task:into-read-only-folder", ["task", "short.toml", "-o", "{ro}/out.npz"], short, expect=E2),
        case("task:under-a-file", ["task", "short.toml", "-o", "afile/out.npz"], short, f, expect=E2, outputs=("afile",)),
        case("task:empty-output", ["task", "short.toml", "-o", ""], short, expect=E2),
        case("task:name-too-long", ["task", "short.toml", "-o", long_name], short, expect=E2),
        case("task:onto-a-fifo", ["task", "short.toml", "-o", "pipe.npz"], short, ("pipe.npz", FIFO)),
        case("ik:into-missing-folder", ["ik", "short.toml", "-o", "nodir/run.npz", "--quiet"], short, expect=E2, needle=out),
        case("ik:onto-existing-dir", ["ik", "short.toml", "-o", "existing_dir", "--quiet"], short, d, expect=E2),
        case("ik:into-read-only-folder", ["ik", "short.toml", "-o", "{ro}/run.npz", "--quiet"], short, expect=E2),
        case("placement:into-missing-folder", ["placement", "--task", "short.toml", "-o", "nodir/p.npz"], short, expect=E2),
        case("placement:onto-existing-dir", ["placement", "--task", "short.toml", "-o", "existing_dir"], short, d, expect=E2),
        case(
            "manipulability:1e6-samples-into-missing-folder-fast",
            ["manipulability", "--samples", "1000000", "--workers", "1", "--quiet", "-o", "nodir/m.npz"],
            expect=E2,
            max_seconds=1.0,
        ),
        case(
            "manipulability:1e6-samples-onto-existing-dir-fast",
            ["manipulability", "--samples", "1000000", "--workers", "1", "--quiet", "-o", "existing_dir"],
            d,
            expect=E2,
            max_seconds=1.0,
        ),
        case("dh2urdf:into-missing-folder", ["dh2urdf", "table.toml", "-o", "nodir/x.urdf"], table, expect=E2, needle=out),
        case("dh2urdf:onto-existing-dir", ["dh2urdf", "table.toml", "-o", "existing_dir"], table, d, expect=E2),
        case("dh2urdf:into-read-only-folder", ["dh2urdf", "table.toml", "-o", "{ro}/x.urdf"], table, expect=E2),
        case(
            "urdf-edit:into-missing-folder",
            ["urdf", "edit", "robot.urdf", "--joint", "joint3", "--xyz", "0", "0.1", "0", "-o", "nodir/e.urdf"],
            urdf,
            expect=E2,
        ),
        case(
            "urdf-edit:onto-existing-dir",
            ["urdf", "edit", "robot.urdf", "--joint", "joint3", "--xyz", "0", "0.1", "0", "-o", "existing_dir"],
            urdf,
            d,
            expect=E2,
        ),
        case("plot:onto-existing-file", ["plot", "run.npz", "-o", "afile"], _run_input(), f, expect=E2, outputs=("afile",)),
        case("plot:into-read-only-folder", ["plot", "run.npz", "-o", "{ro}/figs"], _run_input(), expect=E2),
        case("plot:under-a-file", ["plot", "run.npz", "-o", "afile/figs"], _run_input(), f, expect=E2, outputs=("afile",)),
    ]
    return cases


# ---------------------------------------------------------------------------- options
def _option_cases() -> list[Any]:
    short = ("short.toml", SHORT_TEXT)
    run = _run_input()
    table = ("table.toml", TABLE_TEXT)
    urdf = ("robot.urdf", URDF_TEXT)
    other = ("other.urdf", _urdf(_set("joint3", "origin", "xyz", "0 0.1 0")))
    task_o = {"outputs": ("out.npz",), "npz": ("out.npz",)}
    ik = ["ik", "short.toml", "-o", "out.npz", "--quiet"]
    manip = ["manipulability", "--workers", "1", "--quiet", "-o", "m.npz"]
    manip_o = {"outputs": ("m.npz",), "npz": ("m.npz",)}
    edit = ["urdf", "edit", "robot.urdf", "-o", "e.urdf"]
    dh_edit = ["dh", "edit", "table.toml", "-o", "t2.toml"]
    cases = []
    for v, expect in [("0", E2), ("-1", E2), ("nan", E2), ("inf", E2), ("abc", E2), ("1e-9", E2), ("1e12", E2), ("7", None)]:
        needle = BOUND if v == "1e12" else None
        cases.append(
            case(
                f"task:--rate={v}",
                ["task", "short.toml", "--rate", v, "-o", "out.npz"],
                short,
                expect=expect,
                needle=needle,
                **task_o,
            )
        )
    for v in ("0", "-1", "nan", "1e12"):
        cases.append(case(f"ik:--rate={v}", [*ik, "--rate", v], short, expect=E2, **task_o))
    for label, extra, expect, needle in [
        ("--gain=nan", ["--gain", "nan"], E2, None),
        ("--gain=inf", ["--gain", "inf"], E2, None),
        ("--gain=-1", ["--gain", "-1"], E2, None),
        ("--gain=abc", ["--gain", "abc"], E2, None),
        ("--gain-with--gains", ["--gain", "1", "--gains", "1", "1", "1"], E2, "gain"),
        ("--gains-two-values", ["--gains", "1", "1"], E2, None),
        ("--gains=-1,1,1", ["--gains", "-1", "1", "1"], E2, None),
        ("--gains=nan,1,1", ["--gains", "nan", "1", "1"], E2, None),
        ("--gain=0", ["--gain", "0"], None, None),
        ("--integrator=rk45", ["--integrator", "rk45"], E2, "integrator"),
        ("--integrator=empty", ["--integrator", ""], E2, "integrator"),
        ("--integrator=accurate", ["--integrator", "accurate"], None, None),
        ("--q0-two-values", ["--q0", "0", "0"], E2, "q0"),
        ("--q0-eight-values", ["--q0", *["0"] * 8], E2, "q0"),
        ("--q0-nan", ["--q0", *["nan"] * 7], E2, "q0"),
        ("--q0-inf", ["--q0", *["inf"] * 7], E2, "q0"),
        ("--q0-abc", ["--q0", "abc"], E2, None),
        ("--q0-1e300", ["--q0", *["1e300"] * 7], None, None),
        ("--starts=0", ["--starts", "0"], E2, "starts"),
        ("--starts=-1", ["--starts", "-1"], E2, "starts"),
        ("--starts=1e9", ["--starts", str(10**9)], E2, BOUND),
        ("--starts=1.5", ["--starts", "1.5"], E2, None),
        ("--starts=3", ["--starts", "3"], None, None),
        ("--tool-frame=nosuch", ["--tool-frame", "nosuch"], E2, "nosuch"),
        ("--robot=nosuch", ["--robot", "nosuch"], E2, "nosuch"),
        ("--robot=empty", ["--robot", ""], E2, None),
        ("--urdf=nonexistent", ["--urdf", "nonexistent.urdf"], E2, None),
        ("--urdf-with--robot", ["--urdf", "robot.urdf", "--robot", "ur5"], E2, None),
        ("--check-collisions", ["--check-collisions"], None, None),
        ("--dls", ["--dls"], None, None),
    ]:
        cases.append(case(f"ik:{label}", [*ik, *extra], short, urdf, expect=expect, needle=needle, **task_o))
    for v, expect, needle in [("0", E2, "samples"), ("-1", E2, "samples"), ("1e12", E2, None), (str(10**12), E2, BOUND)]:
        cases.append(case(f"manipulability:--samples={v}", [*manip, "--samples", v], expect=expect, needle=needle, **manip_o))
    for label, extra, expect, needle in [
        ("--grid=0", ["--samples", "2000", "--grid", "0"], E2, "grid"),
        ("--grid=-1", ["--samples", "2000", "--grid", "-1"], E2, "grid"),
        ("--grid=nan", ["--samples", "2000", "--grid", "nan"], E2, "grid"),
        ("--grid=inf", ["--samples", "2000", "--grid", "inf"], E2, "grid"),
        ("--grid=1e-9-many-samples", ["--samples", "60000", "--grid", "1e-9"], E2, BOUND),
        ("--grid=0.01", ["--samples", "2000", "--grid", "0.01"], OK, None),
        ("--chunk=0", ["--samples", "2000", "--chunk", "0"], E2, "chunk"),
        ("--workers=0", ["--samples", "2000", "--workers", "0"], E2, "workers"),
        ("--seed=-1", ["--samples", "2000", "--seed", "-1"], E2, "seed"),
        ("--preset=nosuch", ["--samples", "2000", "--preset", "nosuch"], E2, "preset"),
        ("--jacobian=nosuch", ["--samples", "2000", "--jacobian", "nosuch"], E2, "jacobian"),
        ("--space=nosuch", ["--samples", "2000", "--space", "nosuch"], E2, "space"),
        (
            "--thesis-filter-with--box",
            ["--samples", "2000", "--thesis-filter", "--box", "-1", "-1", "-1", "1", "1", "1"],
            E2,
            None,
        ),
        ("--ref-rpy-without--max-angle", ["--samples", "2000", "--ref-rpy", "0", "0", "0"], E2, None),
        ("--max-angle=-1", ["--samples", "2000", "--ref-rpy", "0", "0", "0", "--max-angle", "-1"], E2, "angle"),
        ("--max-angle=nan", ["--samples", "2000", "--ref-rpy", "0", "0", "0", "--max-angle", "nan"], E2, "angle"),
        ("--ref-rpy=nan", ["--samples", "2000", "--ref-rpy", "nan", "0", "0", "--max-angle", "1"], E2, None),
        ("--box=nan", ["--samples", "2000", "--box", "nan", "0", "0", "1", "1", "1"], E2, "box"),
        ("--box-inverted", ["--samples", "2000", "--box", "1", "1", "1", "0", "0", "0"], E2, "box"),
        ("--tool-frame=nosuch", ["--samples", "2000", "--tool-frame", "nosuch"], E2, "nosuch"),
        ("--robot=nosuch", ["--samples", "2000", "--robot", "nosuch"], E2, "nosuch"),
        ("valid-2000", ["--samples", "2000"], OK, None),
    ]:
        cases.append(case(f"manipulability:{label}", [*manip, *extra], expect=expect, needle=needle, **manip_o))
    cases.append(
        case(
            "manipulability:--box-keeps-no-sample",
            [*manip, "--samples", "2000", "--box", "10", "10", "10", "11", "11", "11", "--grid", "0.01"],
            expect=frozenset({0, 2}),
            stderr_required=True,
            **manip_o,
        )
    )
    for label, extra, expect in [
        ("--origins-not-triples", ["--origins", "1", "2"], E2),
        ("--origins=nan", ["--origins", "nan", "0", "0"], E2),
        ("--origins=1e300", ["--origins", "1e300", "0", "0"], None),
        ("--tilts=nan", ["--origins", "-0.15", "0", "0.15", "--tilts", "nan"], E2),
        ("--task=nosuch", ["--task", "nosuch"], E2),
    ]:
        argv = ["placement", *(["--task", "short.toml"] if "--task" not in extra else []), *extra, "-o", "p.npz"]
        cases.append(case(f"placement:{label}", argv, short, expect=expect, outputs=("p.npz",), npz=("p.npz",)))
    for label, extra, expect in [
        ("--stride=0", ["--stride", "0"], E2),
        ("--stride=-1", ["--stride", "-1"], E2),
        ("--stride=1e12", ["--stride", str(10**12)], None),
        ("--margin=nan", ["--margin", "nan"], E2),
        ("--margin=-1", ["--margin", "-1"], E2),
        ("--margin=inf", ["--margin", "inf"], E2),
        ("--margin=1", ["--margin", "1"], None),
        ("--table", ["--table"], None),
        ("--urdf-other-robot", ["--urdf", "other.urdf"], E2),
        ("--urdf-other-robot-overridden", ["--urdf", "other.urdf", "--override-robot"], None),
        ("--robot=nosuch", ["--robot", "nosuch"], E2),
        ("--tool-frame=nosuch", ["--tool-frame", "nosuch"], E2),
    ]:
        cases.append(case(f"collisions:{label}", ["collisions", "run.npz", *extra], run, other, expect=expect))
    for label, extra, expect in [
        ("--joint=nosuch", ["--joint", "nosuch", "--xyz", "0", "0", "0"], E2),
        ("--xyz=nan", ["--joint", "joint3", "--xyz", "nan", "0", "0"], E2),
        ("--xyz=inf", ["--joint", "joint3", "--xyz", "inf", "0", "0"], E2),
        ("--lower>--upper", ["--joint", "joint3", "--lower", "2", "--upper", "1"], E2),
        ("--lower=nan", ["--joint", "joint3", "--lower", "nan"], E2),
        ("--base-xyz=inf", ["--base-xyz", "inf", "0", "0"], E2),
        ("--base-rpy=nan", ["--base-rpy", "nan", "0", "0"], E2),
        ("--rpy=1e300", ["--joint", "joint3", "--rpy", "1e300", "0", "0"], None),
        ("--xyz-without--joint", ["--xyz", "0", "0", "0"], E2),
        ("nothing-to-change", [], None),
        ("--joint-alone", ["--joint", "joint3"], None),
        ("--joint=tool_fixed", ["--joint", "tool_fixed", "--xyz", "0", "0", "0.01"], None),
        ("--joint=base_fixed--lower", ["--joint", "base_fixed", "--lower", "-1"], E2),
        ("valid-joint3", ["--joint", "joint3", "--xyz", "0", "0.09", "0"], OK),
    ]:
        cases.append(case(f"urdf-edit:{label}", [*edit, *extra], urdf, expect=expect, outputs=("e.urdf",)))
    for label, extra, expect in [
        ("--d=0.09", ["--joint", "joint3", "--d", "0.09"], None),
        ("--joint=nosuch", ["--joint", "nosuch", "--d", "0.1"], E2),
        ("--d=nan", ["--joint", "joint3", "--d", "nan"], E2),
        ("--lower-above-upper", ["--joint", "joint3", "--lower", "5"], E2),
        ("nothing-to-change", ["--joint", "joint3"], E2),
    ]:
        cases.append(case(f"dh-edit:{label}", [*dh_edit, *extra], table, expect=expect, outputs=("t2.toml",)))
    cases.append(case("dh-edit:fifo-table", [*dh_edit, "--joint", "joint3", "--d", "0.1"], ("table.toml", FIFO), expect=E2))
    for label, argv, expect in [
        ("model:--tool-frame=nosuch", ["model", "--tool-frame", "nosuch"], E2),
        ("model:--tool-frame=frame3", ["model", "--tool-frame", "frame3"], OK),
        ("model:--robot=nosuch", ["model", "--robot", "nosuch"], E2),
        ("model:--urdf=nonexistent", ["model", "--urdf", "nonexistent.urdf"], E2),
        ("task:--tool-frame=nosuch", ["task", "short.toml", "--tool-frame", "nosuch", "-o", "out.npz"], E2),
        ("task:--robot=nosuch", ["task", "short.toml", "--robot", "nosuch", "-o", "out.npz"], E2),
        ("cli:no-command", [], E2),
        ("cli:unknown-command", ["frobnicate"], E2),
        ("cli:unknown-option", ["task", "short.toml", "-o", "out.npz", "--frobnicate"], E2),
        ("cli:urdf-without-action", ["urdf"], E2),
    ]:
        cases.append(case(label, argv, short, expect=expect, outputs=("out.npz",) if "-o" in argv else ()))
    return cases


# ---------------------------------------------------------------------------- view and report (meshcat servers)
def _view_cases() -> list[Any]:
    run = _run_input()
    html = ["--html", "out.html"]
    o = {"outputs": ("out.html",)}
    row = int(np.random.default_rng(SEED_RESULT + 2).integers(0, 800))
    return [
        case("view:run-unmodified", ["view", "run.npz", *html], run, expect=OK, **o),
        case(
            f"view:q:nan-row-{row}",
            ["view", "run.npz", *html],
            ("run.npz", FromRun(_with("q", _row_set(row, math.nan)))),
            expect=E2,
            **o,
        ),
        case(
            "view:t-reversed",
            ["view", "run.npz", *html],
            ("run.npz", FromRun(_with("t", lambda a: a[::-1].copy()))),
            expect=E2,
            **o,
        ),
        case("view:t-truncated", ["view", "run.npz", *html], ("run.npz", FromRun(_with("t", lambda a: a[:-5]))), expect=E2, **o),
        case(
            "view:q-6-columns", ["view", "run.npz", *html], ("run.npz", FromRun(_with("q", lambda a: a[:, :6]))), expect=E2, **o
        ),
        case(
            "view:file-truncated", ["view", "run.npz", *html], ("run.npz", FromRun(lambda b: b.run_bytes[:5000])), expect=E2, **o
        ),
        case("view:file-fifo", ["view", "run.npz", *html], ("run.npz", FIFO), expect=E2, **o),
        case("view:--fps=0", ["view", "run.npz", *html, "--fps", "0"], run, expect=E2, **o),
        case("view:--fps=1e9", ["view", "run.npz", *html, "--fps", "1e9"], run, expect=E2, needle=BOUND, **o),
        case("view:--window=5,1", ["view", "run.npz", *html, "--window", "5", "1"], run, expect=E2, **o),
        case("view:--html-into-missing-folder", ["view", "run.npz", "--html", "nodir/out.html"], run, expect=E2, max_seconds=1.0),
        case(
            "view:--html-onto-existing-dir",
            ["view", "run.npz", "--html", "existing_dir"],
            run,
            ("existing_dir", DIRECTORY),
            expect=E2,
        ),
        case(
            "report:onto-existing-file",
            ["report", "short.toml", "-o", "afile", "--quiet"],
            ("short.toml", SHORT_TEXT),
            ("afile", "not a folder\n"),
            expect=E2,
            outputs=("afile",),
            max_seconds=1.0,
        ),
    ]


# ---------------------------------------------------------------------------- issue 21, section 4: every input a clean answer
MASTOID_DIR = preset_path("mastoid").parent / "mastoid"
MASTOID_TEXT = preset_path("mastoid").read_text()
#: A 401-digit integer: beyond float range (TOML and JSON integers are unbounded in Python's parsers).
HUGE_INT = "1" + "0" * 400


def _scaled_stl(data: bytes, factor: float) -> bytes:
    """A binary STL with every vertex multiplied by ``factor`` (float32, as the format stores them)."""
    n = int.from_bytes(data[80:84], "little")
    tri = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n, offset=84).copy()
    tri["v"] = (tri["v"].astype(np.float64) * factor).astype(np.float32)
    return data[:84] + tri.tobytes()


def _nifti(shape: tuple[int, ...], dtype: Any, payload: bytes) -> bytes:
    """A gzipped NIfTI-1 file: a header declaring ``shape`` and ``dtype``, then ``payload`` (possibly far short of it)."""
    import gzip

    import nibabel as nib

    header = nib.Nifti1Header()
    header.set_data_dtype(dtype)
    header.set_data_shape(shape)
    header["vox_offset"] = 352
    return gzip.compress(header.binaryblock + b"\0" * 4 + payload)


def _huge_member(base: Base) -> bytes:
    """The base run with its ``q.npy`` replaced by a 64-byte member whose header declares 7e11 float64 elements."""
    import zipfile

    head = "{'descr': '<f8', 'fortran_order': False, 'shape': (700000000000,), }"
    head += " " * (117 - len(head)) + "\n"
    member = b"\x93NUMPY\x01\x00" + len(head).to_bytes(2, "little") + head.encode() + b"\0" * 64
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(base.run_bytes)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename, member if info.filename == "q.npy" else src.read(info))
    return out.getvalue()


def _npy_of_q(base: Base) -> bytes:
    buf = io.BytesIO()
    np.save(buf, base.arrays["q"])
    return buf.getvalue()


def _mastoid(text: str = MASTOID_TEXT, cavity: bytes | None = None, nerve: bytes | None = None, **files: Any) -> list[Any]:
    """The mastoid task (``text``) and its meshes (``cavity``/``nerve`` replacing the shipped STLs) as case inputs."""
    out: list[Any] = [("mastoid.toml", text)]
    out.append(("mastoid/cavity.stl", cavity if cavity is not None else (MASTOID_DIR / "cavity.stl").read_bytes()))
    out.append(("mastoid/nerve.stl", nerve if nerve is not None else (MASTOID_DIR / "nerve.stl").read_bytes()))
    out.extend(files.items())
    return out


_STUDY = """name = "tiny"
[robot]
dh = "table.toml"
[[parameter]]
name = "joint3.d"
lower = LOWER
upper = UPPER
[[task]]
file = "short.toml"
[objective]
maximize = "min_mu1"
[search]
method = "random"
budget = 2
seed = 0
"""


def _study_text(lower: str = "0.05", upper: str = "0.12") -> str:
    return _STUDY.replace("LOWER", lower).replace("UPPER", upper)


def _study_folder(rows: list[dict[str, str]] | None = None, inputs: str | None = "", table: bytes | None = None) -> list[Any]:
    """A study (study.toml, its robot and task) and its folder ``st`` as ``optimize`` leaves it after two evaluations.

    ``rows`` edit the table's cells (by column) of rows 0 and 1; ``inputs`` replaces inputs.json (None: deleted);
    ``table`` replaces evaluations.csv's bytes.
    """
    import tempfile

    from robosculpt.analysis.study.evaluate import judge
    from robosculpt.analysis.study.metrics import METRICS
    from robosculpt.analysis.study.study import Study
    from robosculpt.analysis.study.table import columns, metric_names

    text = _study_text()
    with tempfile.TemporaryDirectory() as scratch:  # the study as the case's folder holds it: its inputs.json
        for name, content in (("study.toml", text), ("table.toml", TABLE_TEXT), ("short.toml", SHORT_TEXT)):
            (Path(scratch) / name).write_text(content)
        study = Study.load(Path(scratch) / "study.toml")
    cols = columns(study)
    lines = [",".join(cols)]
    task_lines = [",".join(["index", "task", "anatomy", "status", "reason", *METRICS])]
    for index, d3 in ((0, 0.0946), (1, 0.1123)):
        metrics = {m: 0.001 * (k + 1) for k, m in enumerate(metric_names(study))}
        status, reason, violation = judge(study, metrics)
        cells = {"index": str(index), "joint3.d": repr(d3), **{m: repr(metrics[m]) for m in metric_names(study)}}
        cells.update(status=status, feasible=str(status == "ok").lower(), reason=reason, violation=repr(violation))
        cells.update(seconds="1.000000", worker="w", decided_at="0")
        cells.update((rows or [{}, {}])[index])
        lines.append(",".join(cells[c] for c in cols))
        task_lines.append(",".join([str(index), "short", "false", "ok", "", *(repr(metrics[m]) for m in METRICS)]))
    recorded = json.dumps(study.inputs(), indent=1) + "\n"
    out: list[Any] = [("study.toml", text), ("table.toml", TABLE_TEXT), ("short.toml", SHORT_TEXT), ("st/study.toml", text)]
    out.append(("st/evaluations.csv", table if table is not None else ("\n".join(lines) + "\n")))
    out.append(("st/tasks.csv", "\n".join(task_lines) + "\n"))
    if inputs is not None:
        out.append(("st/inputs.json", inputs or recorded))
    return out


_GARBAGE: dict[str, int] = {}


def _garbage_scheduler() -> str:
    """``tcp://127.0.0.1:PORT`` of a server (a thread of the test process) that answers every connection with text."""
    if "port" not in _GARBAGE:
        import socket
        import threading

        server = socket.socket()
        server.bind(("127.0.0.1", 0))
        server.listen(16)
        _GARBAGE["port"] = server.getsockname()[1]

        def serve() -> None:
            while True:
                conn, _ = server.accept()
                with contextlib.suppress(OSError):
                    conn.sendall(b"Unable to allocate this, HTTP/1.1 200 OK\r\n" * 50)
                    conn.close()

        threading.Thread(target=serve, daemon=True, name="garbage-scheduler").start()
    return f"tcp://127.0.0.1:{_GARBAGE['port']}"


def _input_cases() -> list[Any]:
    short = ("short.toml", SHORT_TEXT)
    task = ["task", "task.toml", "-o", "out.npz"]
    task_o = {"outputs": ("out.npz",), "npz": ("out.npz",)}
    mesh = ["task", "mastoid.toml", "-o", "out.npz"]
    mesh_o = {"outputs": ("out.npz",), "npz": ("out.npz",), "timeout": 120.0, "max_seconds": 120.0}
    view = ["view", "run.npz", "--html", "out.html"]
    resume = ["optimize", "study.toml", "-o", "st", "--resume", "--workers", "1", "--quiet"]
    resume_o = {"outputs": ("st",)}
    cases = []

    def t(label: str, text: str, needle: str | None, expect: frozenset[int] = E2) -> None:
        cases.append(case(f"input:task:{label}", task, ("task.toml", text), expect=expect, needle=needle, **task_o))

    # exit 70 before: integers beyond float range, deep nesting, a huge raster
    t("turns=10**400", SHORT_TEXT.replace("turns = 2\n", f"turns = {HUGE_INT}\n"), "path.turns")
    t("height=10**400", SHORT_TEXT.replace("height = 0.060", f"height = {HUGE_INT}"), "cone.height")
    t("rate=-10**400", SHORT_TEXT.replace("rate = 800.0", f"rate = -{HUGE_INT}"), "path.rate")
    t("semi_axes=[10**400]*3", SHORT_TEXT + f"\n[patient]\nsemi_axes = [{HUGE_INT}, 1, 1]\n", "semi_axes")
    raster = SHORT_TEXT.replace('kind = "side_to_side"', 'kind = "raster"\nlayers = LAYERS').replace("turns = 2\n", "")
    t("raster-layers=10**400", raster.replace("LAYERS", HUGE_INT), "path.layers")
    t("raster-layers=1e9", raster.replace("LAYERS", "1000000000"), BOUND)
    t("5000-deep-array", SHORT_TEXT.replace("height = 0.060", "height = " + "[" * 5000 + "]" * 5000), "nested")
    t("40-deep-array", SHORT_TEXT.replace("height = 0.060", "height = " + "[" * 40 + "]" * 40), "nested")
    t("units=['mm']", MASTOID_TEXT.replace('units = "mm"', 'units = ["mm"]'), "units")
    t("units=1", MASTOID_TEXT.replace('units = "mm"', "units = 1"), "units")
    # [patient]: booleans are booleans, lengths are lengths (refused by every command, task included)
    for label, table, needle in [
        ('table="no"', 'table = "no"', "patient.table"),
        ("table=1", "table = 1", "patient.table"),
        ("table_size=0,0,0", "table = true\ntable_size = [0, 0, 0]", "table_size"),
        ("table_size-negative", "table = true\ntable_size = [-0.6, 0.5, 0.05]", "table_size"),
        ("table_size=1e308", "table = true\ntable_size = [1e308, 0.5, 0.05]", "table_size"),
        ("semi_axes=1e308", "semi_axes = [1e308, 1e308, 1e308]", "semi_axes"),
        ("semi_axes=scalar-1e308", "semi_axes = 1e308", "semi_axes"),
        ("table_gap=1e308", "table = true\ntable_gap = 1e308", "table_gap"),
        ("margin=1e308", "margin = 1e308", "patient.margin"),
    ]:
        t(f"patient:{label}", SHORT_TEXT + f"\n[patient]\n{table}\n", needle)
    t("patient:table=true-valid", SHORT_TEXT + "\n[patient]\ntable = true\n", None, OK)
    cases.append(
        case(
            "input:ik--check-collisions:patient-table='no'",
            ["ik", "task.toml", "-o", "run.npz", "--quiet", "--check-collisions"],
            ("task.toml", SHORT_TEXT + '\n[patient]\ntable = "no"\n'),
            expect=E2,
            needle="patient.table",
            outputs=("run.npz",),
        )
    )
    # a section so small that the path's terms underflow (NaN arrays, exit 0 before)
    for v in ("1e-300", "1e-7"):
        t(f"section_radius={v}", SHORT_TEXT.replace("section_radius = 0.020", f"section_radius = {v}"), "section_radius")
    # DH tables: integers beyond float range, 3000 joints, deep nesting
    dh = ["dh2urdf", "table.toml", "-o", "x.urdf"]
    big = _table_with_joints(3000)
    for label, text, needle in [
        ("d=10**400", TABLE_TEXT.replace("d = 0.07", f"d = {HUGE_INT}", 1), "d"),
        ("3000-joints", _dumps(big), "too many joints"),
        ("5000-deep-array", TABLE_TEXT + "\nextra = " + "[" * 5000 + "]" * 5000 + "\n", "nested"),
    ]:
        cases.append(case(f"input:dh2urdf:{label}", dh, ("table.toml", text), expect=E2, needle=needle, outputs=("x.urdf",)))
    # result files: a .npy where an .npz is read, a member declaring 7e11 elements, a stopped run's half record, q = 1e308
    fm = _set_array("failure_message", np.array("stuck"))
    for command, argv in (("collisions", ["collisions", "run.npz"]), ("view", view), ("plot", ["plot", "run.npz", "-o", "figs"])):
        o = {"outputs": ("out.html",)} if command == "view" else ({"outputs": ("figs",)} if command == "plot" else {})
        marks = pytest.mark.subprocess if command == "view" else ()
        for label, spec, needle in [
            ("npy-not-npz", FromRun(_npy_of_q), "npy"),
            ("member-declares-7e11-elements", FromRun(_huge_member), "declares"),
            ("failure_message-without-failure_time", FromRun(fm), "failure_time"),
            ("q=1e308", FromRun(_with("q", lambda a: np.full_like(a, 1e308))), "q"),
            ("failure_time-text", FromRun(lambda b: {**fm(b), "failure_time": np.array("x")}), "failure_time"),
        ]:  # fmt: skip
            cases.append(case(f"input:{command}:{label}", argv, ("run.npz", spec), expect=E2, needle=needle, marks=marks, **o))
    # meshes: rescaled to metres (must work), memory and work bounded before anything is allocated or planned
    cavity_m = _scaled_stl((MASTOID_DIR / "cavity.stl").read_bytes(), 1e-3)
    nerve_m = _scaled_stl((MASTOID_DIR / "nerve.stl").read_bytes(), 1e-3)
    metres = MASTOID_TEXT.replace('units = "mm"', 'units = "m"')
    cases.append(case("input:task:mastoid-in-metres", mesh, *_mastoid(metres, cavity_m, nerve_m), expect=OK, **mesh_o))
    cavity_big = _scaled_stl((MASTOID_DIR / "cavity.stl").read_bytes(), 14.0)  # 0.29 m across: inside the 0.3 m limit
    nerve_big = _scaled_stl((MASTOID_DIR / "nerve.stl").read_bytes(), 14.0)
    for label, spec, needle in [
        ("rate=1e9", _mastoid(MASTOID_TEXT.replace("rate = 200.0", "rate = 1e9")), BOUND),
        ("rate=5e4-too-many-samples", _mastoid(MASTOID_TEXT.replace("rate = 200.0", "rate = 5e4")), BOUND),
        ("cavity-0.29m", _mastoid(cavity=cavity_big, nerve=nerve_big), BOUND),
        ("step_over=1e-6", _mastoid(MASTOID_TEXT.replace("step_over = 0.5", "step_over = 1e-6")), BOUND),
        ("layer_depth=1e-9", _mastoid(MASTOID_TEXT.replace("layer_depth = 0.001", "layer_depth = 1e-9")), BOUND),
    ]:
        cases.append(case(f"input:task:mastoid:{label}", mesh, *spec, expect=E2, needle=needle, **mesh_o))
    label_map = MASTOID_TEXT.replace('kind = "mesh"', 'kind = "label"').replace("mastoid/cavity.stl", "map.nii.gz")
    rgb = np.zeros(8, dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")]).tobytes() * 64
    for label, shape, dtype, payload, needle in [
        ("rgb", (8, 8, 8), np.dtype([("R", "u1"), ("G", "u1"), ("B", "u1")]), rgb, "RGB"),
        ("declares-3.97e9-voxels", (1600, 1600, 1550), np.uint8, b"\0" * 4096, BOUND),
    ]:
        spec = _mastoid(label_map, **{"map.nii.gz": _nifti(shape, dtype, payload)})
        cases.append(case(f"input:task:label-map:{label}", mesh, *spec, expect=E2, needle=needle, **mesh_o))
    # studies: bounds of +-1e308, integers beyond float range, a scheduler answering garbage
    dry = ["optimize", "study.toml", "--dry-run"]
    study_inputs = (("table.toml", TABLE_TEXT), short)
    for label, lo, hi, needle in [
        ("bounds=+-1e308", "-1e308", "1e308", "lower"),
        ("upper=1e308", "0.05", "1e308", "upper"),
        ("lower=-10**400", f"-{HUGE_INT}", "0.12", "lower"),
    ]:
        study = ("study.toml", _study_text(lo, hi))
        cases.append(case(f"input:optimize:{label}", dry, study, *study_inputs, expect=E2, needle=needle))
    for command, argv in [
        ("optimize", ["optimize", "study.toml", "-o", "new", "--quiet", "--scheduler", "{garbage}"]),
        ("manipulability", ["manipulability", "--samples", "2000", "--quiet", "-o", "m.npz", "--scheduler", "{garbage}"]),
    ]:
        o = {"outputs": ("new",)} if command == "optimize" else {"outputs": ("m.npz",)}
        cases.append(
            case(f"input:{command}:scheduler-answers-garbage", argv, ("study.toml", _study_text()), *study_inputs,
                 expect=E2, needle="scheduler", **o)
        )  # fmt: skip
    # optimize --resume: the folder's files are input too
    for label, kw, needle in [
        ("evaluations-not-utf8", {"table": b"index,joint3.d\n\xff\xfe garbage\n"}, "UTF-8"),
        ("inputs.json-garbled", {"inputs": '{"robot": "abc", '}, "inputs.json"),
        ("inputs.json-5000-deep", {"inputs": "[" * 5000 + "]" * 5000}, "inputs.json"),
        ("inputs.json-a-list", {"inputs": "[1, 2]"}, "inputs.json"),
        ("inputs.json-deleted", {"inputs": None}, "inputs.json"),
        ("inputs.json-other-task", {"inputs": json.dumps({"robot": "0" * 64, "task short": "1" * 64})}, "changed"),
        ("objective-nan", {"rows": [{"min_mu1": "nan"}, {}]}, "status"),
        ("objective-inf", {"rows": [{}, {"min_mu1": "inf"}]}, "status"),
        ("parameter-inf", {"rows": [{"joint3.d": "inf"}, {}]}, "finite"),
        ("violation-nan", {"rows": [{"violation": "nan"}, {}]}, "violation"),
        ("ok-row-breaking-its-constraint", {"rows": [{"status": "infeasible"}, {}]}, "status"),
    ]:
        cases.append(case(f"input:optimize--resume:{label}", resume, *_study_folder(**kw), expect=E2, needle=needle, **resume_o))
    # report --screenshot: a switch (its PNG goes into the report's folder), it must work
    cases.append(
        case(
            "input:report:--screenshot",
            ["report", "small_head.toml", "-o", "rep", "--screenshot", "--quiet"],
            ("small_head.toml", SHORT_TEXT + "\n[patient]\nsemi_axes = [0.04, 0.04, 0.04]\n"),  # clear of the arm: exit 0
            expect=OK,
            outputs=("rep", "rep/scene.png", "rep/index.html"),
            npz=("rep/run.npz",),
            timeout=180.0,
            max_seconds=180.0,
            limit_memory=False,
            marks=(pytest.mark.subprocess, pytest.mark.browser),
        )
    )
    return cases


TASK_CASES = _task_cases()
DH_CASES = _dh_cases()
URDF_CASES = _urdf_cases()
RESULT_CASES = _result_cases()
OUTPUT_CASES = _output_cases()
OPTION_CASES = _option_cases()
VIEW_CASES = _view_cases()
INPUT_CASES = _input_cases()
ALL_CASES = TASK_CASES + DH_CASES + URDF_CASES + RESULT_CASES + OUTPUT_CASES + OPTION_CASES + VIEW_CASES + INPUT_CASES
_ids = [p.id for p in ALL_CASES]
if len(set(_ids)) != len(_ids):
    raise RuntimeError(f"duplicate fuzz case ids: {sorted({i for i in _ids if _ids.count(i) > 1})}")


# ---------------------------------------------------------------------------- running a case
def _quiet_main(argv: list[str]) -> int:
    with redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
        return main(argv)


@pytest.fixture(scope="module")
def warm(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Every command once in the test process, so that the forked copies find the heavy modules imported and
    the IK kernels loaded instead of importing them in each case. Failures here are the cases' to report."""
    folder = tmp_path_factory.mktemp("fuzz_warm")
    (folder / "short.toml").write_text(SHORT_TEXT)
    f = {k: str(folder / k) for k in ("short.toml", "run.npz", "m.npz", "x.urdf", "e.urdf", "p.npz", "figs")}
    for argv in (
        ["ik", f["short.toml"], "-o", f["run.npz"], "--quiet"],
        ["collisions", f["run.npz"], "--stride", "8"],
        ["plot", f["run.npz"], "-o", f["figs"]],
        ["manipulability", "--samples", "2000", "--workers", "1", "--quiet", "-o", f["m.npz"]],
        ["dh2urdf", str(default_table_path()), "-o", f["x.urdf"]],
        ["urdf", "edit", f["x.urdf"], "--joint", "joint3", "--xyz", "0", "0.1", "0", "-o", f["e.urdf"]],
        ["placement", "--task", f["short.toml"], "-o", f["p.npz"]],
        ["model", "--robot", "nosuch"],
    ):
        with contextlib.suppress(Exception, SystemExit):
            _quiet_main(argv)
    with contextlib.suppress(Exception):
        import robosculpt.view.static_page  # noqa: F401 - meshcat, for the view cases


@pytest.fixture(scope="module")
def base_run(tmp_path_factory: pytest.TempPathFactory) -> Base:
    """One valid short run (``ik short.toml``, exit 0) and its task file, for the result-file mutations."""
    folder = tmp_path_factory.mktemp("fuzz_base")
    (folder / "short.toml").write_text(SHORT_TEXT)
    f = {k: str(folder / k) for k in ("short.toml", "run.npz", "task.npz")}
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        status = main(["ik", f["short.toml"], "-o", f["run.npz"], "--quiet"])
        task_status = main(["task", f["short.toml"], "-o", f["task.npz"]])
    assert (status, task_status) == (0, 0), f"the short task no longer runs, the result-file cases have no base: {err.getvalue()}"
    with np.load(folder / "run.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return Base((folder / "run.npz").read_bytes(), arrays, (folder / "task.npz").read_bytes())


def _vm_bytes() -> int:
    match = re.search(r"VmSize:\s+(\d+) kB", Path("/proc/self/status").read_text())
    return int(match.group(1)) * 1024 if match else 0


def _on_alarm(signum: int, frame: Any) -> None:
    raise CaseTimeout(f"no answer within {TIMEOUT:g} s")


@dataclass
class Outcome:
    """What one invocation of main did (reported by the forked copy that ran it)."""

    status: int | None
    out: str
    err: str
    warned: list[str]
    seconds: float
    exception: str = ""  # "Type: message", empty when none escaped
    where: str = ""  # the innermost robosculpt frame of the exception (or of the hang)
    trace: str = ""
    hung: bool = False
    crashed: str = ""  # the signal that killed the copy, and faulthandler's stacks


def _where(exc: BaseException) -> str:
    """The innermost robosculpt frame of the exception's traceback (and the innermost frame, if elsewhere)."""
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if "/robosculpt/" in f.filename.replace(os.sep, "/")]
    text = ""
    if ours:
        f = ours[-1]
        text = f"robosculpt/{f.filename.replace(os.sep, '/').split('/robosculpt/')[-1]}:{f.lineno} in {f.name}"
    theirs = [f for f in frames if not f.filename.endswith("test_fuzz.py")]  # not this file's alarm handler
    if theirs and (not ours or theirs[-1] is not ours[-1]):
        last = theirs[-1]
        text += f" (innermost: {last.filename}:{last.lineno} in {last.name})"
    return text or "no frame"


def _child(argv: list[str], folder: Path, files: dict[str, Path], env: dict[str, str], case_: Case) -> None:
    """In the forked copy: run main(argv) in ``folder`` with fds 1 and 2 on files, a timer and a memory limit."""
    os.setpgid(0, 0)  # its own process group: a meshcat server it starts goes with it
    os.chdir(folder)
    os.environ.update(env)
    for fd, name in ((1, "out"), (2, "err")):
        target = os.open(files[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(target, fd)
        os.close(target)
    sys.stdout = open(1, "w", encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    root = logging.getLogger()  # logging as in the real command: no pytest capture handlers, warnings to stderr
    for handler in list(root.handlers):
        root.removeHandler(handler)
    root.setLevel(logging.WARNING)
    crash = open(files["crash"], "w")  # noqa: SIM115 - open until os._exit
    faulthandler.enable(file=crash)  # a segfault writes the Python stack here
    faulthandler.dump_traceback_later(STACKS_TIMEOUT + case_.timeout - TIMEOUT, exit=True, file=crash)  # stuck in C code
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = _vm_bytes() + MEMORY_HEADROOM
    if case_.limit_memory:
        resource.setrlimit(resource.RLIMIT_AS, (limit if hard == resource.RLIM_INFINITY else min(limit, hard), hard))
    signal.signal(signal.SIGALRM, _on_alarm)
    result: dict[str, Any] = {"status": None, "exception": "", "where": "", "trace": "", "hung": False}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for quiet in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", quiet)
        t0 = time.perf_counter()
        try:
            signal.setitimer(signal.ITIMER_REAL, case_.timeout)
            try:
                result["status"] = main(list(argv))
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
        except SystemExit as exc:  # argparse's error() after its one line
            if isinstance(exc.code, int) or exc.code is None:
                result["status"] = exc.code or 0
            else:
                result["exception"] = f"SystemExit: {exc.code!r}"
        except CaseTimeout as exc:
            result.update(hung=True, exception=f"CaseTimeout: {exc}", where=_where(exc), trace=traceback.format_exc())
        except BaseException as exc:  # noqa: B036 - anything that escapes main is the finding
            result.update(exception=f"{type(exc).__name__}: {exc}", where=_where(exc), trace=traceback.format_exc())
        result["seconds"] = time.perf_counter() - t0
    result["warned"] = [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught]
    if not isinstance(result["status"], (int, type(None))):
        result["exception"] = f"main returned {result['status']!r}, not an int"
        result["status"] = None
    sys.stdout.flush()
    sys.stderr.flush()
    import ctypes

    ctypes.CDLL(None).fflush(None)  # C stdio buffers (native libraries' messages)
    files["result"].write_text(json.dumps(result))


def _invoke(argv: list[str], folder: Path, scratch: Path, tag: str, case_: Case, env: dict[str, str] | None = None) -> Outcome:
    """main(argv) in a forked copy of this process (a native crash ends only the copy); its outcome."""
    files = {k: scratch / f"{tag}.{k}" for k in ("out", "err", "crash", "result")}
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the copy never returns into pytest
        code = 0
        try:
            _child(argv, folder, files, env or {}, case_)
        except BaseException:  # noqa: B036
            code = 1
        finally:
            os._exit(code)
    deadline = time.monotonic() + KILL_TIMEOUT + case_.timeout - TIMEOUT
    pause, killed = 0.0005, False
    while True:
        done, wait_status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:  # stuck where neither SIGALRM nor faulthandler could act
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            _, wait_status = os.waitpid(pid, 0)
            killed = True
            break
        time.sleep(pause)
        pause = min(2 * pause, 0.02)
    with contextlib.suppress(ProcessLookupError, PermissionError):  # whatever the copy left running in its group
        os.killpg(pid, signal.SIGKILL)

    def read(name: str) -> str:
        path = files[name]
        return path.read_bytes().decode("utf-8", "backslashreplace") if path.exists() else ""

    out, err, crash = read("out"), read("err"), read("crash")
    if files["result"].exists():
        r = json.loads(files["result"].read_text())
        return Outcome(r["status"], out, err, r["warned"], r["seconds"], r["exception"], r["where"], r["trace"], r["hung"])
    if killed:
        return Outcome(None, out, err, [], KILL_TIMEOUT, "killed", "", "", hung=True, crashed=crash)
    if os.WIFSIGNALED(wait_status):
        sig = signal.Signals(os.WTERMSIG(wait_status)).name
        return Outcome(None, out, err, [], math.nan, crashed=f"killed by {sig}\n{crash}")
    code = os.WEXITSTATUS(wait_status)
    hung = "Timeout" in crash
    return Outcome(None, out, err, [], math.nan, f"the copy ended without a result (exit {code})", hung=hung, crashed=crash)


def _prepare(case_: Case, folder: Path, base: Base | None, ro_dirs: list[Path]) -> list[str]:
    """Write the case's inputs into ``folder`` and return its argv."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, spec in case_.inputs:
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)  # inputs in subfolders: a study folder, a mesh beside its task
        if isinstance(spec, FromRun):
            assert base is not None
            spec = spec.make(base)
        if isinstance(spec, dict):
            with open(path, "wb") as fh:
                np.savez(fh, **spec)
        elif isinstance(spec, str):
            path.write_bytes(spec.encode("utf-8"))
        elif isinstance(spec, bytes):
            path.write_bytes(spec)
        elif spec is FIFO:
            os.mkfifo(path)
        elif spec is DIRECTORY:
            path.mkdir()
        elif isinstance(spec, Sparse):
            with open(path, "wb") as fh:
                fh.truncate(spec.size)
        else:
            raise TypeError(f"unknown input spec {spec!r}")
    argv = list(case_.argv)
    if any("{ro}" in a for a in argv):
        if os.geteuid() == 0:  # root ignores permissions: a folder even root cannot create files in (EACCES)
            ro = "/sys"
        else:
            ro_dir = folder / "ro"
            ro_dir.mkdir()
            ro_dir.chmod(0o500)
            ro_dirs.append(ro_dir)
            ro = "ro"
        argv = [a.replace("{ro}", ro) for a in argv]
    if "{garbage}" in argv:
        argv = [_garbage_scheduler() if a == "{garbage}" else a for a in argv]
    return argv


def _snapshot(path: Path) -> Any:
    if path.is_symlink() or not path.exists():
        return None
    if path.is_dir():
        return ("dir", sorted(str(p.relative_to(path)) for p in path.rglob("*")))
    if path.is_file():
        return ("file", hashlib.sha256(path.read_bytes()).hexdigest())
    return ("other",)


def _nonfinite(path: Path) -> list[str]:
    """Float arrays of an .npz holding NaN or inf (beyond MAY_HOLD_INF's inf), or why it cannot be read."""
    bad = []
    try:
        with np.load(path, allow_pickle=False) as z:
            for k in z.files:
                a = z[k]
                if a.dtype.kind not in "fc":
                    continue
                may_inf = any(k == n or (n.endswith("_") and k.startswith(n)) for n in MAY_HOLD_INF)
                if may_inf:
                    if np.isnan(a).any():
                        bad.append(f"{k} holds NaN")
                elif not np.isfinite(a).all():
                    bad.append(f"{k} holds {int((~np.isfinite(a)).sum())} non-finite values")
    except Exception as exc:  # a written result that cannot be read back is a finding too
        bad.append(f"cannot be read back: {type(exc).__name__}: {exc}")
    return bad


def _stack(text: str) -> str:
    """faulthandler's dump down to the package's frames (the test's and pytest's frames cut)."""
    lines = text.strip().splitlines()
    cut = next((i for i, ln in enumerate(lines) if "test_fuzz.py" in ln), len(lines))
    return "\n".join(lines[:cut])


def _check(case_: Case, o: Outcome, folder: Path, before: dict[str, Any], step: str) -> list[str]:
    """The contract's violations of one invocation, as lines naming what happened."""
    p: list[str] = []
    err_lines = o.err.splitlines()
    if o.crashed and not o.hung:
        p.append(f"CRASH: {_stack(o.crashed)}")
    if o.hung:
        p.append(f"HANG: {o.exception} (stuck at {o.where or 'native code'})" + (f"\n{_stack(o.crashed)}" if o.crashed else ""))
    elif o.exception:
        p.append(f"EXCEPTION escaped main: {o.exception[:400]} (raised at {o.where})")
    if "Traceback" in o.out or "Traceback" in o.err:
        p.append("TRACEBACK printed")
    if o.status is not None:
        if o.status not in ALLOWED:
            p.append(f"EXIT {o.status} (allowed 0, 2, 3, 4)")
        elif case_.expect is not None and o.status not in case_.expect and step == "main":
            p.append(
                f"EXIT {o.status} where {sorted(case_.expect)} was expected" + (" (garbage accepted)" if o.status == 0 else "")
            )
        if o.status == 2:
            if len(err_lines) != 1 or not err_lines[0].startswith("robosculpt: error:"):
                p.append(f"STDERR not one 'robosculpt: error:' line ({len(err_lines)} lines)")
            elif case_.needle and step == "main" and not re.search(case_.needle, err_lines[0], re.IGNORECASE):
                p.append(f"MESSAGE lacks /{case_.needle}/")
        else:
            stray = [ln for ln in err_lines if not ln.startswith("robosculpt: ")]
            if stray:
                p.append(f"STDERR line not from robosculpt beside exit {o.status}: {stray[0][:200]!r}")
        if o.warned:
            p.append(f"PYTHON WARNING on stderr ({len(o.warned)}): {o.warned[0][:300]}")
        if case_.stderr_required and step == "main" and not err_lines:
            p.append(f"SILENT: exit {o.status} without a line on stderr")
        if o.status == 0 and re.search(r"(?<![\w.])[-+]?nan(?![\w])", o.out, re.IGNORECASE):
            p.append("NaN printed on success: " + next(ln for ln in o.out.splitlines() if "nan" in ln.lower())[:200])
    if step == "main":
        if o.seconds > case_.max_seconds and not o.hung:
            p.append(f"SLOW: {o.seconds:.1f} s (bound {case_.max_seconds:g} s; the output location is checked before the work)")
        for rel in case_.outputs:
            now = _snapshot(folder / rel)
            if o.status == 2 and now != before[rel] and not (before[rel] is None and now == ("dir", [])):
                p.append(f"HALF-WRITTEN: exit 2 but {rel} changed ({str(before[rel])[:60]} -> {str(now)[:100]})")
            if o.status == 0 and now is None:
                p.append(f"MISSING OUTPUT: exit 0 but {rel} was not written")
        for rel in case_.npz:
            path = folder / rel
            if o.status in (0, 3, 4) and path.is_file() and _snapshot(path) != before[rel]:
                for bad in _nonfinite(path):
                    p.append(f"NON-FINITE in {rel} with exit {o.status}: {bad}")
    leftovers = sorted(str(t.relative_to(folder)) for t in folder.rglob(".*.tmp"))
    if leftovers:
        p.append(f"TMP LEFT: {leftovers}")
    return p


def _run(case_: Case, tmp_path: Path, request: Any) -> None:
    case_id = request.node.callspec.id
    request.getfixturevalue("warm")
    base = request.getfixturevalue("base_run") if any(isinstance(x, FromRun) for _, x in case_.inputs) else None
    ro_dirs: list[Path] = []
    request.addfinalizer(lambda: [d.chmod(0o700) for d in ro_dirs])
    folder, scratch = tmp_path / "case", tmp_path / "scratch"
    scratch.mkdir()
    argv = _prepare(case_, folder, base, ro_dirs)
    before = {rel: _snapshot(folder / rel) for rel in (*case_.outputs, *case_.npz)}
    o = _invoke(argv, folder, scratch, "main", case_)
    problems = _check(case_, o, folder, before, "main")
    report = [f"case {case_id}: robosculpt {' '.join(map(repr, argv))} -> exit {o.status} in {o.seconds:.2f} s"]
    followup = None
    if case_.then is not None and o.status == 0 and not problems:
        followup = _invoke(list(case_.then), folder, scratch, "then", case_)
        more = _check(case_, followup, folder, {}, "then")
        if followup.status not in (0, None):
            more.append(f"THEN {' '.join(case_.then)} gave exit {followup.status} on the file the command wrote")
        problems += [f"[then {' '.join(case_.then)}] {m}" for m in more]
    if not problems:
        return
    for label, x in (("", o), ("then: ", followup)):
        if x is None:
            continue
        report.append(f"{label}stderr: {x.err.strip()[:600]!r}")
        if x.trace:
            report.append(f"{label}traceback (last lines):\n" + "\n".join(x.trace.strip().splitlines()[-12:]))
    if o.status is not None and o.status not in ALLOWED and "internal error" in o.err:
        debug = tmp_path / "debug"
        d = _invoke(_prepare(case_, debug, base, ro_dirs), debug, scratch, "debug", case_, {"ROBOSCULPT_DEBUG": "1"})
        if d.exception:
            report.append(f"rerun with ROBOSCULPT_DEBUG=1: {d.exception[:400]} at {d.where}")
            report.append("\n".join(d.trace.strip().splitlines()[-12:]))
    pytest.fail("\n".join([*report, *("  - " + m for m in problems)]), pytrace=False)


# ---------------------------------------------------------------------------- the tests
@pytest.mark.parametrize("case_", TASK_CASES)
def test_task_file(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


@pytest.mark.parametrize("case_", DH_CASES)
def test_dh_table(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


@pytest.mark.parametrize("case_", URDF_CASES)
def test_urdf(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


@pytest.mark.parametrize("case_", RESULT_CASES)
def test_result_file(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


@pytest.mark.parametrize("case_", OUTPUT_CASES)
def test_output_location(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


@pytest.mark.parametrize("case_", OPTION_CASES)
def test_option(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


@pytest.mark.parametrize("case_", INPUT_CASES)
def test_input(case_: Case, tmp_path: Path, request: Any) -> None:
    """Issue 21, section 4: the inputs that ended in an internal error, were accepted as nonsense, or had no bound."""
    _run(case_, tmp_path, request)


@pytest.mark.subprocess
@pytest.mark.parametrize("case_", VIEW_CASES)
def test_view_and_report(case_: Case, tmp_path: Path, request: Any) -> None:
    _run(case_, tmp_path, request)


def test_enough_cases() -> None:
    """The issue asks for at least 300 mutated inputs; the view cases stay few (each starts a server)."""
    assert len(ALL_CASES) >= 300
    assert len(VIEW_CASES) <= 15
