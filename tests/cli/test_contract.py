"""Regression tests of the CLI contract's fixes found by tests/cli/test_fuzz.py, one small case each, in-process."""

from __future__ import annotations

import math
import os
import sys
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from robosculpt import schema
from robosculpt._resources import default_table_path, default_urdf_path
from robosculpt._validate import finite_vector
from robosculpt.cli import main
from robosculpt.errors import InvalidInput, ModelError
from robosculpt.model import DHTable, Robot
from robosculpt.model.rotations import check_rotation
from robosculpt.model.urdf_check import check_urdf, quiet_native_stderr
from robosculpt.task.cone.cavity import Cone

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

URDF = default_urdf_path().read_text()
_BACK = '<joint name="back" type="fixed"><parent link="link7"/><child link="base_link"/></joint>'


def _one_error_line(capfd: pytest.CaptureFixture[str]) -> str:
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error: "), err
    return err[0]


def test_committed_urdf_passes_the_check() -> None:
    assert check_urdf(URDF).get("name")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (URDF.replace("</robot>", _BACK + "</robot>"), "two parent joints"),
        (URDF.replace("</robot>", '<link name="orphan"/></robot>'), "more than one root link"),
        (URDF.replace("</robot>", "</robot><robot name='x'/>"), "not well-formed"),
        (URDF.replace('name="joint3"', 'name="&joint3;"'), "undefined entity"),
        (URDF.replace("<robot ", "<robut ", 1).replace("</robot>", "</robut>"), "not a URDF"),
        (URDF.replace('type="revolute"', 'type="screw"', 1), "unknown joint type"),
    ],
)
def test_urdf_check_refuses(text: str, needle: str) -> None:
    with pytest.raises(ModelError, match=needle):
        check_urdf(text, "robot.urdf")


def test_a_cycle_is_refused_before_pinocchio_sees_it() -> None:
    with pytest.raises(ModelError, match="base_link"):
        Robot.from_urdf_string(URDF.replace("</robot>", _BACK + "</robot>"))


def test_limits_lower_above_upper_refused_with_one_line(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    root = ET.fromstring(URDF)
    limit = root.find("./joint[@name='joint5']/limit")
    assert limit is not None
    limit.set("lower", "1")
    limit.set("upper", "-1")
    (tmp_path / "robot.urdf").write_text(ET.tostring(root, encoding="unicode"))
    assert main(["model", "--urdf", str(tmp_path / "robot.urdf")]) == 2
    assert "joint 'joint5' <limit lower>: lower limit above upper limit" in _one_error_line(capfd)


def test_quiet_native_stderr_drops_fd2_and_restores_it(capfd: pytest.CaptureFixture[str]) -> None:
    with quiet_native_stderr():
        os.write(2, b"native noise\n")
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"


def test_urdf_edit_leaves_no_output_when_the_edit_does_not_load(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "robot.urdf").write_text(URDF.replace('name="joint5" type="revolute"', 'name="joint5" type="continuous"'))
    out = tmp_path / "e.urdf"
    argv = ["urdf", "edit", str(tmp_path / "robot.urdf"), "--joint", "joint3", "--xyz", "0", "0.1", "0", "-o", str(out)]
    assert main(argv) == 2
    _one_error_line(capfd)
    assert not out.exists()


def test_dh2urdf_writes_nothing_past_the_joint_bound(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    import tomli_w

    doc = tomllib.loads(default_table_path().read_text())
    row = {"type": "revolute", "theta": 0.0, "d": 0.01, "a": 0.0, "alpha": math.pi / 2, "lower": -1.0, "upper": 1.0}
    doc["joint"] = [{"name": f"joint{i + 1}", **row} for i in range(51)]
    (tmp_path / "t.toml").write_text(tomli_w.dumps(doc))
    assert main(["dh2urdf", str(tmp_path / "t.toml"), "-o", str(tmp_path / "x.urdf")]) == 2
    assert "50" in _one_error_line(capfd)
    assert not (tmp_path / "x.urdf").exists()


def test_a_fifo_as_dh_table_is_refused_without_opening_it(tmp_path: Path) -> None:
    fifo = tmp_path / "table.toml"
    os.mkfifo(fifo)
    done: list[BaseException] = []

    def load() -> None:
        try:
            DHTable.load(fifo)
        except BaseException as exc:  # noqa: B036 - handed to the test thread
            done.append(exc)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(5.0)
    if worker.is_alive():  # unblock the reader before failing
        with open(fifo, "w"):
            pass
        pytest.fail("DHTable.load blocked on a FIFO")
    assert isinstance(done[0], InvalidInput) and "regular file" in str(done[0])


def test_dh_lengths_and_names_are_bounded() -> None:
    doc = tomllib.loads(default_table_path().read_text())
    doc["joint"][2]["d"] = 1e300
    with pytest.raises(InvalidInput, match=r"^joint\[2\] \('joint3'\)\.d: out of range \(got 1e\+300, expected <= 100.0\)$"):
        DHTable.from_dict(doc)
    doc["joint"][2]["d"] = -1e300
    with pytest.raises(InvalidInput, match=r"expected >= -100.0"):
        DHTable.from_dict(doc)
    doc = tomllib.loads(default_table_path().read_text())
    doc["name"] = {"a": 1}
    with pytest.raises(InvalidInput, match="name"):
        DHTable.from_dict(doc)


@pytest.mark.parametrize("value", [[True, 0.0, 0.0], ["1", "0", "0"], np.array([1.0, 0.0, 0.0]) > 0])
def test_finite_vector_refuses_booleans_and_text(value: object) -> None:
    with pytest.raises(InvalidInput):
        finite_vector(value, "v", 3)


def test_rotation_of_strings_is_refused() -> None:
    with pytest.raises(InvalidInput, match="numeric"):
        check_rotation([["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]], "R")


def test_cone_dimensions_are_bounded() -> None:
    with pytest.raises(InvalidInput, match="at most 10 m"):
        Cone(np.zeros(3), np.eye(3), clearance_margin=1e300)


def _run_like(n: int, q: np.ndarray | None = None) -> dict[str, np.ndarray]:
    return {
        schema.KIND: np.array("trajectory"),
        schema.T: np.arange(n, dtype=float),
        schema.Q: np.zeros((n, 7)) if q is None else q,
    }


def test_result_files_need_samples_and_numeric_q() -> None:
    schema.validate(_run_like(3))
    with pytest.raises(InvalidInput, match="no samples"):
        schema.validate(_run_like(0))
    with pytest.raises(InvalidInput, match="not numeric"):
        schema.validate(_run_like(3, np.ones((3, 7), dtype=bool)))


def test_no_command_is_one_error_line(capfd: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "no command" in _one_error_line(capfd)


# ---------------------------------------------------------------- issue 21, section 4: the boundary validators
def test_toml_integers_are_64_bit_and_nesting_is_bounded() -> None:
    from robosculpt._validate import MAX_TOML_DEPTH, parse_toml

    assert parse_toml(f"a = {2**63 - 1}\nb = {-(2**63)}", "f.toml") == {"a": 2**63 - 1, "b": -(2**63)}  # TOML 1.0's range
    with pytest.raises(InvalidInput, match=r"f.toml: t.k\[1\]: integer out of range"):
        parse_toml(f"[t]\nk = [1, {2**63}]", "f.toml")
    ok = "[" * MAX_TOML_DEPTH + "]" * MAX_TOML_DEPTH  # a key's value is level 1, each array inside it one more
    assert parse_toml(f"a = {ok}", "f.toml")
    with pytest.raises(InvalidInput, match=r"f.toml: a(\[0\]){32}: nested too deeply"):
        parse_toml(f"a = [{ok}]", "f.toml")
    with pytest.raises(InvalidInput, match="nested too deeply"):
        parse_toml("a = " + "[" * 5000 + "]" * 5000, "f.toml")  # the parser's own recursion


def test_numbers_beyond_float_range_and_text_switches_are_refused() -> None:
    from robosculpt._validate import boolean, finite_number

    with pytest.raises(InvalidInput, match=r"x: out of range \(got 'an integer of about 401 digits'"):
        finite_number(10**400, "x")
    assert finite_number(2**1000, "x") == float(2**1000)  # large but a float
    assert boolean(np.bool_(True), "t") is True and boolean(False, "t") is False
    for bad in ("no", "false", 0, 1, None):
        with pytest.raises(InvalidInput, match="t: must be true or false"):
            boolean(bad, "t")


def test_load_npz_refuses_an_npy_and_a_member_declaring_more_than_it_holds(tmp_path: Path) -> None:
    import io
    import zipfile

    from robosculpt.io import load_npz, save_npz

    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(InvalidInput, match=r"a single array \(.npy\)"):
        load_npz(tmp_path / "a.npy")
    save_npz(tmp_path / "ok.npz", {"q": np.arange(6.0).reshape(2, 3)})
    np.testing.assert_array_equal(load_npz(tmp_path / "ok.npz")["q"], np.arange(6.0).reshape(2, 3))
    buf = io.BytesIO()
    np.save(buf, np.zeros(4))
    short = buf.getvalue()[:-8]  # the header declares 4 float64 (32 bytes), the member holds 24
    with zipfile.ZipFile(tmp_path / "short.npz", "w") as z:
        z.writestr("q.npy", short)
    with pytest.raises(InvalidInput, match="array 'q' declares 32 bytes of data, the file holds 24"):
        load_npz(tmp_path / "short.npz")


def test_a_stopped_runs_record_goes_together() -> None:
    run = _run_like(3)
    schema.validate({**run, schema.FAILURE_TIME: np.array(1.0), schema.FAILURE_MESSAGE: np.array("stuck")})
    with pytest.raises(InvalidInput, match="failure_time: the record of a stopped run is incomplete"):
        schema.validate({**run, schema.FAILURE_MESSAGE: np.array("stuck")})
    with pytest.raises(InvalidInput, match="failure_time: has the wrong type"):
        schema.validate({**run, schema.FAILURE_TIME: np.array("soon"), schema.FAILURE_MESSAGE: np.array("stuck")})
    with pytest.raises(InvalidInput, match=r"q: joint value out of range \(got '-2e\+06 at index \(1, 3\)'"):
        q = np.zeros((3, 7))
        q[1, 3] = -2e6
        schema.validate(_run_like(3, q))


def test_a_raster_is_bounded_before_its_waypoints_are_laid() -> None:
    from robosculpt.task.cone.paths import MAX_WAYPOINTS, Raster

    path = Raster(0.02, 5, 1.0, 0.001)  # the shipped raster's size: a few hundred waypoints
    assert path.length > 5 * 0.02
    layers = int(MAX_WAYPOINTS / (2 * 0.02 / 0.001 + 3)) + 1
    with pytest.raises(InvalidInput, match=f"path.layers: too many waypoints .*at most {MAX_WAYPOINTS}"):
        Raster(0.02, layers, 1.0, 0.001)


def test_a_non_finite_objective_is_infeasible() -> None:
    from robosculpt.analysis.study.evaluate import judge
    from robosculpt.analysis.study.metrics import METRICS
    from robosculpt.analysis.study.study import Study

    text = (
        f'name = "t"\n[robot]\ndh = "{default_table_path()}"\n[[parameter]]\nname = "joint3.d"\nlower = 0.05\nupper = 0.12\n'
        '[[task]]\nfile = "task1"\n[objective]\nmaximize = "min_table_distance"\n[search]\nmethod = "random"\nbudget = 2\n'
    )
    study = Study.from_text(text)
    metrics = dict.fromkeys(METRICS, 0.5)
    assert judge(study, metrics) == ("ok", "", 0.0)
    for bad in (math.inf, math.nan):  # inf: no table was measured; NaN: nothing was
        status, reason, violation = judge(study, {**metrics, "min_table_distance": bad})
        assert (status, violation) == ("infeasible", math.inf) and "not a finite number" in reason


def test_a_huge_integer_of_the_wrong_type_is_named_by_its_digit_count() -> None:
    """An argument check's message shows a 5001-digit int by its size (Python cannot print it past 4300 digits)."""
    from robosculpt._validate import instance_of

    with pytest.raises(InvalidInput, match="an integer of about 5001 digits"):
        instance_of(10**5000, str, "name", "a text")
