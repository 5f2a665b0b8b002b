"""The CLI's numbers and arrays must not move: every command against tests/data/baseline.json.

The baseline was written by scripts/capture_baseline.py from the code before the package
was reorganised into subpackages. Each command is rerun here in-process through
:func:`robosculpt.cli.main` in a fresh folder, and compared with it:

* the exit status;
* every array of every output file: dtype, shape and sha256 of its bytes (so ``ik task1``
  and ``ik task2``, the thesis integrator, reproduce q(t) to 0 difference); JSON files
  key by key (wall-clock entries dropped by the script). Files may gain entries (report's
  summary.json now also records the robot and the patient), none may lose or change one;
* every number printed before is printed again, in the same order of lines. The wording
  of some lines changed on purpose ("VIOLATED, first at"; the placement rejection reason,
  which now reads "(arm_head, margin 0.005 m): -0.002935 m at t = 32.95 s (...); VIOLATED,
  first at t = 7.67 s" and so prints the margin before the distance): so old lines must map,
  in order, to new lines that hold each of their numbers (as a multiset, compared as floats),
  and no old number may be missing or changed.
"""

import importlib.util
import json
import re
from collections import Counter
from pathlib import Path

import pytest

from robosculpt.cli import main

ROOT = Path(__file__).resolve().parents[2]
BASELINE = json.loads((ROOT / "tests" / "data" / "baseline.json").read_text())


def _load_capture_script():
    spec = importlib.util.spec_from_file_location("capture_baseline", ROOT / "scripts" / "capture_baseline.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


capture = _load_capture_script()
COMMANDS = capture.COMMANDS
normalise = capture.normalise
digest_file = capture.digest_file

#: Commands that start another process: report's meshcat server. (manipulability's pool starts
#: only for more than one work item; 20000 samples are one chunk, run in this process.)
STARTS_PROCESSES = {"report_task1"}

#: A number not glued to a word (``link5_0``, ``ik1.npz``, ``mu1`` hold none).
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?!\w)")


def numbers(line):
    return [float(x) for x in NUMBER.findall(line)]


def run_in_process(argv, capsys):
    capsys.readouterr()
    status = main(list(argv))
    return status, capsys.readouterr().out


def unmatched_lines(old_lines, new_lines):
    """Old lines whose numbers no later new line holds (lines matched in order, numbers as multisets)."""
    missing = []
    j = 0
    for old in old_lines:
        want = Counter(numbers(old))
        for jj in range(j, len(new_lines)):
            if not want - Counter(numbers(new_lines[jj])):
                j = jj + 1
                break
        else:
            missing.append(old)
    return missing


def test_number_matching_catches_a_changed_number():
    """The comparison itself: a reworded line passes, a changed or dropped number does not."""
    old = ["  max position error         5.726e-06 m at t = 28.66 s", "Test 1   (-0.150, 0.000, 0.150)  0.0006614"]
    assert unmatched_lines(old, ["  max position error  5.726e-06 m (t = 28.66 s)", "Test 1 (-0.15, 0, 0.15) 0.0006614"]) == []
    assert unmatched_lines(old, ["  max position error  5.727e-06 m at t = 28.66 s", old[1]]) == [old[0]]
    assert unmatched_lines(old, [old[1], old[0]]) == [old[1]]  # order of lines kept
    assert numbers("link5_0 - head at -0.002935 m < 0.005 m, ik1.npz, mu1 = 1e-3") == [-0.002935, 0.005, 1e-3]


def _params():
    out = []
    for name in COMMANDS:
        marks = [pytest.mark.subprocess] if name in STARTS_PROCESSES else []
        out.append(pytest.param(name, id=name, marks=marks))
    return out


def test_baseline_covers_every_command():
    assert set(BASELINE) == set(COMMANDS)
    for name, cmd in COMMANDS.items():
        assert BASELINE[name]["argv"] == cmd["argv"]


@pytest.mark.parametrize("name", _params())
def test_command_output_unchanged(name, tmp_path, monkeypatch, capsys):
    cmd, want = COMMANDS[name], BASELINE[name]
    monkeypatch.chdir(tmp_path)
    if "after" in cmd:  # e.g. collisions reads the file ik --check-collisions wrote
        status, _ = run_in_process(COMMANDS[cmd["after"]]["argv"], capsys)
        assert status == BASELINE[cmd["after"]]["status"]
    status, stdout = run_in_process(cmd["argv"], capsys)
    assert status == want["status"], f"{name}: exit status {status}, was {want['status']}"

    for fname, arrays in want["files"].items():
        path = tmp_path / fname
        assert path.is_file(), f"{name}: {fname} not written"
        got = digest_file(path)  # {array: [dtype, shape, sha256]}, or a JSON file's entries
        lost = sorted(set(arrays) - set(got))
        assert lost == [], f"{name}: {fname} lost {lost}"
        changed = [k for k in arrays if got[k] != arrays[k]]
        assert changed == [], f"{name}: {fname} changed {changed}"  # new entries (e.g. provenance) may be added

    lines = normalise(stdout)
    missing = unmatched_lines(want["stdout"], lines)
    assert missing == [], (
        f"{name}: numbers printed before are gone or changed in:\n" + "\n".join(missing) + ("\nnow printed:\n" + "\n".join(lines))
    )


@pytest.mark.parametrize("name", ["ik_task1", "ik_task2"])
def test_thesis_integrator_trajectory_bit_for_bit(name, tmp_path, monkeypatch, capsys):
    """ik task1 / task2: q(t) of the thesis integrator reproduced to 0 difference (its sha256), named apart."""
    monkeypatch.chdir(tmp_path)
    cmd = COMMANDS[name]
    assert run_in_process(cmd["argv"], capsys)[0] == 0
    (fname,) = cmd["files"]
    got = digest_file(tmp_path / fname)
    for key in ("q", "qdot", "err_pos", "err_ori", "t"):
        assert got[key] == BASELINE[name]["files"][fname][key], f"{name}: {key} moved"
