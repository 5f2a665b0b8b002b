"""Other robots through the CLI: a cone task placed for Panda runs (the finger's stroke is no concern of a run
without the set-point row), and the start's printed |e| is its real error (oracle: Pinocchio's own FK of
example-robot-data's model at the written q0)."""

import re

import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

from robosculpt import schema
from robosculpt._resources import preset_path
from robosculpt.cli import main
from robosculpt.model import Robot
from robosculpt.model.rotations import rot_x

PANDA_POSTURE = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02, 0.02]


def placed_task(folder, robot, posture):
    """Task 1's cone placed where ``robot``'s tool is at ``posture``, the axis into the cavity; 2 s at 100 Hz."""
    T = robot.fk(np.array(posture))
    R = T[:3, :3] @ rot_x(np.pi)
    text = preset_path("task1").read_text()
    text = re.sub(r"^origin = .*$", f"origin = {T[:3, 3].tolist()}", text, flags=re.M)
    text = re.sub(r"^rotation = .*$", f"rotation = {R.tolist()}", text, flags=re.M)
    text = text.replace("duration = 60.0", "duration = 2.0").replace("turns = 10", "turns = 2")
    text = text.replace("rate = 800.0", "rate = 100.0")
    text = text.replace("[ik]\n", f"[ik]\ninitial_guess = {list(posture)}\ncollisions = false\n")
    path = folder / "placed.toml"
    path.write_text(text)
    return path


def printed_error(out):
    return float(re.search(r"\|e\| = ([0-9.e+-]+), (\d+) iterations", out).group(1))


def start_error_oracle(name, tool, q0, p0, R0, rows):
    model = erd.load(name).model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    M = data.oMf[model.getFrameId(tool)]
    e = [np.linalg.norm(p0 - M.translation)]
    if rows == "full":
        e.append(np.linalg.norm(pin.log3(R0 @ M.rotation.T)))
    elif rows == "axis":
        e.append(np.arccos(np.clip(R0[:, 2] @ M.rotation[:, 2], -1.0, 1.0)))
    return float(np.linalg.norm(e))


def test_a_cone_task_placed_for_panda_runs_with_the_fingers_locked(tmp_path, capsys):
    task = placed_task(tmp_path, Robot.from_example_robot_data("panda"), PANDA_POSTURE)
    run = tmp_path / "panda.npz"
    argv = ["ik", str(task), "--robot", "panda", "--formulation", "constrained", "--rows", "full", "--clearance", "off"]
    status = main([*argv, "--lock", "panda_finger_joint1", "panda_finger_joint2", "-o", str(run), "--quiet"])
    captured = capsys.readouterr()
    assert status == 0, captured.err  # before: refused, "q7_d outside the stroke ... expected in [0.0, 0.04] m"
    with np.load(run) as z:
        q0, p0, R0, q = z[schema.Q0], z[schema.P][0], z[schema.R][0], z[schema.Q]
    np.testing.assert_array_equal(q[:, 7:], np.broadcast_to(q0[7:], q[:, 7:].shape))  # the fingers held
    oracle = start_error_oracle("panda", "panda_hand_tcp", q0, p0, R0, "full")
    assert oracle < 1e-9
    assert printed_error(captured.out) == pytest.approx(oracle, rel=0.06, abs=1e-12)


def test_the_ur5_start_prints_its_real_error(tmp_path, capsys):
    """Task 1 is placed for RoBoSculpt: on the UR5 the start misses it, and says by how much (it printed 0 before)."""
    run = tmp_path / "ur5.npz"
    argv = ["ik", "task1", "--robot", "ur5", "--formulation", "constrained", "--rows", "axis", "--clearance", "off"]
    main([*argv, "--rate", "100", "-o", str(run), "--quiet"])
    captured = capsys.readouterr()
    with np.load(run) as z:
        q0, p0, R0 = z[schema.Q0], z[schema.P][0], z[schema.R][0]
    oracle = start_error_oracle("ur5", "tool0", q0, p0, R0, "axis")
    assert oracle > 0.01
    assert printed_error(captured.out) == pytest.approx(oracle, rel=0.06)
    assert int(re.search(r"(\d+) iterations", captured.out).group(1)) > 0
    assert "the start is |e| = " in captured.err and "off the task's first pose" in captured.err
