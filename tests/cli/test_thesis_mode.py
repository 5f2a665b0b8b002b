"""The CLI's numbers and arrays must not move: every command against tests/data/baseline.json.

Each command of ``scripts/capture_baseline.py`` is rerun here in-process through
:func:`robosculpt.cli.main` in a fresh folder, and compared with the record, on any machine:

* the exit status;
* every array of every output file: dtype and shape exactly, and the recorded rows
  (every k-th, the last, each column's extremes; ``tests/data/baseline_arrays.npz``) within
  the script's :func:`tolerance`: 1e-12 of the array's scale for what is computed directly,
  looser for finite-difference rates, 1e-12 m or rad for tracking errors; counts, flags and
  names exactly. Files may gain entries (provenance), none may lose one; JSON outputs entry by
  entry;
* every number printed before is printed again, in the same order of lines, to within one
  unit of its last printed digit. The wording of some lines changed on purpose (e.g. the
  placement rejection reason now prints the margin before the distance), so old lines must
  map, in order, to new lines that hold each of their numbers.

Bit for bit on one machine is the developer's check, not a test: ``python
scripts/capture_baseline.py --check`` (see its docstring).
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from robosculpt.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _load_capture_script():
    spec = importlib.util.spec_from_file_location("capture_baseline", ROOT / "scripts" / "capture_baseline.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


capture = _load_capture_script()
COMMANDS = capture.COMMANDS
RECORD_PATH = ROOT / "tests" / "data" / "baseline.json"
BASELINE = json.loads(RECORD_PATH.read_text())

#: Commands that start another process: report's meshcat server. (manipulability's pool starts
#: only for more than one work item; 20000 samples are one chunk, run in this process.)
STARTS_PROCESSES = {"report_task1"}


@pytest.fixture(scope="module")
def samples():
    with np.load(capture.samples_path(RECORD_PATH), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def run_in_process(argv, capsys):
    capsys.readouterr()
    status = main(list(argv))
    return status, capsys.readouterr().out


def file_differences(command, fname, path, want, samples):
    """What moved in one output file against the record (empty: nothing)."""
    if fname.endswith(".json"):
        return capture.compare_json(json.loads(path.read_text()), want, fname)
    out = []
    with np.load(path, allow_pickle=False) as z:
        for name, meta in want.items():
            if name not in z.files:
                out.append(f"{fname}: lost {name}")
                continue
            key = f"{command}:{fname}:{name}"
            why = capture.compare_array(name, z[name], meta, samples[key + "@rows"], samples[key])
            if why:
                out.append(f"{fname}: {why}")
    return out


# ---------------------------------------------------------------- the comparison itself


def test_number_matching_catches_a_changed_number():
    """A reworded line passes, a number changed beyond its last printed digit or dropped does not."""
    old = ["  max position error         5.726e-06 m at t = 28.66 s", "Test 1   (-0.150, 0.000, 0.150)  0.0006614"]
    reworded = ["  max position error  5.726e-06 m (t = 28.66 s)", "Test 1 (-0.15, 0, 0.15) 0.0006614"]
    assert capture.unmatched_lines(old, reworded) == []
    assert capture.unmatched_lines(old, ["  max position error  5.727e-06 m at t = 28.66 s", old[1]]) == []  # last digit
    assert capture.unmatched_lines(old, ["  max position error  5.728e-06 m at t = 28.66 s", old[1]]) == [old[0]]
    assert capture.unmatched_lines(old, [old[1], old[0]]) == [old[1]]  # order of lines kept
    assert capture.unmatched_lines(["0.043 0.043"], ["0.043"]) == ["0.043 0.043"]  # each number needs its own
    assert capture.unmatched_lines(["|e| = 1.3e-16"], ["|e| = 2.2e-16"]) == []  # noise at machine precision
    assert [v for v, _ in capture.printed_numbers("link5_0 - head at -0.002935 m < 0.005 m, ik1.npz, mu1 = 1e-3")] == [
        -0.002935,
        0.005,
        1e-3,
    ]
    assert [u for _, u in capture.printed_numbers("5.726e-06 0.043 48001 2.")] == pytest.approx([1e-9, 1e-3, 1.0, 1.0])
    # where a flat minimum is reached is not a number of the result; where a margin is first crossed is
    line = "  self       min  0.043 m at t = 11.91 s (link4_1 - link6_0); VIOLATED, first at t = 7.67 s"
    assert [v for v, _ in capture.printed_numbers(line)] == [0.043, 7.67]


def test_array_comparison_catches_a_moved_value():
    """Rows within the tolerance pass; a step beyond it, a new NaN, a changed flag or shape do not."""
    rng = np.random.default_rng(7)
    q = rng.uniform(-2.0, 2.0, (5000, 7))
    rows = capture.sampled_rows(q)
    assert rows.size <= capture.MAX_ROWS + 1 + 2 * 7 and rows[-1] == 4999
    assert set(q.argmax(axis=0)) <= set(rows) and set(q.argmin(axis=0)) <= set(rows)
    meta = {"dtype": q.dtype.str, "shape": list(q.shape), "scale": float(np.abs(q).max())}
    want = q[rows]
    assert capture.compare_array("q", q + 1e-13, meta, rows, want) is None  # below 1e-12 of the scale 2
    moved = q.copy()
    moved[rows[3], 2] += 1e-11
    assert "moved by 1.000e-11" in capture.compare_array("q", moved, meta, rows, want)
    assert capture.compare_array("qdot", moved, meta, rows, want) is None  # a rate: 1e-9 of its scale
    nan = q.copy()
    nan[rows[1], 0] = np.nan
    assert "NaN" in capture.compare_array("q", nan, meta, rows, want)
    assert "float64[5000, 6]" in capture.compare_array("q", q[:, :6], meta, rows, want).replace("<f8", "float64")
    flags = np.zeros(5000, bool)
    fmeta = {"dtype": flags.dtype.str, "shape": [5000], "scale": 0.0}
    frows = capture.sampled_rows(flags)
    flipped = flags.copy()
    flipped[frows[2]] = True
    assert capture.compare_array("dls_active", flipped, fmeta, frows, flags[frows]) == "dls_active: entries changed"
    # tracking errors are judged in their own units, not against their own tiny scale
    err = rng.normal(0, 1e-6, (5000, 3))
    emeta = {"dtype": err.dtype.str, "shape": [5000, 3], "scale": float(np.abs(err).max())}
    erows = capture.sampled_rows(err)
    assert capture.compare_array("err_pos", err + 5e-13, emeta, erows, err[erows]) is None
    assert capture.compare_array("err_pos", err + 5e-12, emeta, erows, err[erows]) is not None
    # a placement's arrays are judged by their kind (qdot_norm_1 is a rate)
    assert capture.tolerance("qdot_norm_1", 0.5) == pytest.approx(5e-10) and capture.tolerance("mu1_0", 1.0) == 1e-12


def test_json_comparison():
    want = {"a": 1.0, "b": [1, 2.5], "c": {"d": None, "e": "x"}}
    assert capture.compare_json({"a": 1.0 + 1e-12, "b": [1, 2.5], "c": {"d": None, "e": "x"}, "new": 3}, want) == []
    assert capture.compare_json({"a": 1.0 + 1e-6, "b": [1, 2.5], "c": {"d": None, "e": "x"}}, want) == [".a: 1.000001, was 1.0"]
    assert capture.compare_json({"a": 1.0, "b": [1], "c": {"e": "x"}}, want) == [".b: length changed", ".c.d: lost"]
    dist = {"collisions": {"min_distance_m": {"arm_head": -0.0029351}}}
    assert capture.compare_json({"collisions": {"min_distance_m": {"arm_head": -0.0029359}}}, dist, "s.json") == []  # GJK
    assert capture.compare_json({"collisions": {"min_distance_m": {"arm_head": -0.0029551}}}, dist) != []
    check = {"verdict": {"checks": [{"value_m": -0.0029351024, "time_s": 32.95, "first_violation_s": 7.67}]}}
    moved = {"verdict": {"checks": [{"value_m": -0.0029351022, "time_s": 47.5, "first_violation_s": 7.67}]}}
    assert capture.compare_json(moved, check) == []  # GJK's distance; where the flat minimum was reached
    crossed = {"verdict": {"checks": [{"value_m": -0.0029551, "time_s": 32.95, "first_violation_s": 7.7}]}}
    assert capture.compare_json(crossed, check) == [
        ".verdict.checks[0].value_m: -0.0029551, was -0.0029351024",
        ".verdict.checks[0].first_violation_s: 7.7, was 7.67",
    ]
    said = {"reason": "arm-head -2.94 mm (link5_0 - head), first at t = 7.67 s, worst at t = 32.95 s"}
    tie = {"reason": "arm-head -2.94 mm (link5_0 - head), first at t = 7.67 s, worst at t = 32.96 s"}
    assert capture.compare_json(tie, said) == []  # where a flat minimum was reached, as in printed lines
    for other in ("-2.96 mm (link5_0 - head), first at t = 7.67 s", "-2.94 mm (link4_0 - head), first at t = 7.67 s",
                  "-2.94 mm (link5_0 - head), first at t = 7.69 s"):  # fmt: skip
        moved = {"reason": f"arm-head {other}, worst at t = 32.95 s"}
        assert capture.compare_json(moved, said) == [f".reason: {moved['reason']!r}, was {said['reason']!r}"]


def test_bitwise_check_names_what_moved():
    """The developer's check: any changed bit of an array is reported, by command, file and array."""
    entry = {"status": 0, "stdout": ["x"], "files": {"a.npz": {"q": {"sha256": "1"}, "t": {"sha256": "2"}}}}
    moved = {"status": 0, "stdout": ["x"], "files": {"a.npz": {"q": {"sha256": "3"}, "t": {"sha256": "2"}}}}
    assert capture.bitwise_differences({"ik": entry}, {"ik": entry}) == []
    assert capture.bitwise_differences({"ik": moved}, {"ik": entry}) == ["ik: a.npz: q not bit for bit"]


# ---------------------------------------------------------------- the commands


def _params():
    out = []
    for name in COMMANDS:
        marks = [pytest.mark.subprocess] if name in STARTS_PROCESSES else []
        out.append(pytest.param(name, id=name, marks=marks))
    return out


def test_baseline_covers_every_command(samples):
    assert set(BASELINE) - {capture.META} == set(COMMANDS)
    for name, cmd in COMMANDS.items():
        assert BASELINE[name]["argv"] == cmd["argv"]
        for fname, arrays in BASELINE[name]["files"].items():
            if not fname.endswith(".json"):
                assert all(f"{name}:{fname}:{a}" in samples for a in arrays)


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Each command run once, in its own folder: name -> (status, printed lines, folder)."""
    done = {}

    def run(name, capsys):
        if name not in done:
            cmd = COMMANDS[name]
            if "after" in cmd:  # e.g. collisions reads the file ik --check-collisions wrote: run beside it
                status, _, folder = run(cmd["after"], capsys)
                assert status == BASELINE[cmd["after"]]["status"]
            else:
                folder = tmp_path_factory.mktemp(name)
            with pytest.MonkeyPatch.context() as mp:
                mp.chdir(folder)
                status, stdout = run_in_process(cmd["argv"], capsys)
            done[name] = (status, capture.normalise(stdout), folder)
        return done[name]

    return run


@pytest.mark.parametrize("name", _params())
def test_command_output_unchanged(name, ran, capsys, samples):
    want = BASELINE[name]
    status, lines, folder = ran(name, capsys)
    assert status == want["status"], f"{name}: exit status {status}, was {want['status']}"

    for fname, arrays in want["files"].items():
        path = folder / fname
        assert path.is_file(), f"{name}: {fname} not written"
        moved = file_differences(name, fname, path, arrays, samples)
        assert moved == [], f"{name}: " + "; ".join(moved)

    missing = capture.unmatched_lines(want["stdout"], lines)
    assert missing == [], (
        f"{name}: numbers printed before are gone or changed in:\n" + "\n".join(missing) + ("\nnow printed:\n" + "\n".join(lines))
    )


@pytest.mark.parametrize("name", ["ik_task1", "ik_task2"])
def test_thesis_integrator_trajectory_holds(name, ran, capsys, samples):
    """ik task1 / task2, the thesis integrator: q(t) and its errors at every recorded row within the tolerance
    (q: 1e-12 of its scale), named apart from the other arrays (the run is the one compared above)."""
    status, _, folder = ran(name, capsys)
    assert status == 0
    (fname,) = COMMANDS[name]["files"]
    want = BASELINE[name]["files"][fname]
    with np.load(folder / fname) as z:
        for key in ("q", "qdot", "err_pos", "err_ori", "t"):
            prefix = f"{name}:{fname}:{key}"
            assert capture.compare_array(key, z[key], want[key], samples[prefix + "@rows"], samples[prefix]) is None
