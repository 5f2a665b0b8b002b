"""Results that cannot be talked into "ok" (issue 21, part 3): a result is judged with the robot and patient the
user names, a bare trajectory says that its patient was not checked, and a stopped run opens in every command.

The oracles: distances recomputed with coal on Pinocchio's own collision model of the URDF (not the package's
CollisionScene), at the written joint values.
"""

import hashlib
import re

import numpy as np
import pytest
from oracles.distances import arm_head_oracle

from robosculpt import schema
from robosculpt._resources import default_urdf_path
from robosculpt.cli import main
from robosculpt.io import save_npz
from robosculpt.task.cone.cavity import Cone
from robosculpt.task.patient import PatientModel
from robosculpt.view import read_static_html

MARGIN = 0.005


def load(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def thinner(urdf_text, factor=0.2):
    """The URDF with every collision cylinder's radius scaled by ``factor`` (the visuals untouched)."""

    def block(m):
        return re.sub(r'radius="([0-9.eE+-]+)"', lambda r: f'radius="{float(r.group(1)) * factor!r}"', m.group(0))

    return re.sub(r"<collision.*?</collision>", block, urdf_text, flags=re.S)


def with_robot(data, urdf_text, **extra):
    out = dict(data)
    out[schema.ROBOT_URDF] = np.array(urdf_text)
    out[schema.ROBOT_SHA256] = np.array(hashlib.sha256(urdf_text.encode()).hexdigest())  # an intact record
    out.update(extra)
    return out


@pytest.fixture(scope="module")
def checked_run(tmp_path_factory):
    """The thesis's Task 1 at 100 Hz with its collisions: link 5 is inside the head (exit 4)."""
    folder = tmp_path_factory.mktemp("checked")
    run = folder / "run.npz"
    assert main(["ik", "task1", "--rate", "100", "--check-collisions", "-o", str(run), "--quiet"]) == 4
    return folder, run, load(run)


def arm_head_printed(out):
    return float(out.split("arm_head")[1].split()[1])


def test_an_edited_robot_record_is_refused_and_the_named_robot_finds_the_violation(checked_run, tmp_path, capsys):
    _, _, data = checked_run
    edited = tmp_path / "edited.npz"
    thin = thinner(str(data[schema.ROBOT_URDF]))
    save_npz(edited, with_robot(data, thin))
    q = data[schema.Q][::8]
    patient = [data[k] for k in (schema.PATIENT_CENTRE, schema.PATIENT_ROTATION, schema.PATIENT_SEMI_AXES)]
    # the trap is real: judged with the recorded (thinner) robot, the run would keep the margin
    assert arm_head_oracle(thin, q, *patient) > MARGIN
    capsys.readouterr()
    assert main(["collisions", str(edited), "--stride", "8"]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error: ") and f"{edited}: {schema.ROBOT_SHA256}" in err[0]
    assert captured.out == ""
    # --override-robot: judged with the named robot (the default RoBoSculpt), the output says so, and finds it
    assert main(["collisions", str(edited), "--stride", "8", "--override-robot"]) == 4
    out = capsys.readouterr().out
    assert out.startswith("robot overridden: judged with ")
    oracle = arm_head_oracle(default_urdf_path().read_text(), np.r_[q, data[schema.Q][-1:]], *patient)
    assert oracle < 0.0  # link 5 inside the head
    assert arm_head_printed(out) == pytest.approx(oracle, rel=6e-4, abs=5e-7)
    assert "verdict: unsafe: arm-head" in out


def test_another_tool_frame_and_an_edited_patient_are_refused(checked_run, tmp_path, capsys):
    _, run, data = checked_run
    assert main(["collisions", str(run), "--tool-frame", "frame6"]) == 2
    assert f"{run}: {schema.ROBOT_TOOL_FRAME}" in capsys.readouterr().err
    slim = tmp_path / "slim_head.npz"
    save_npz(slim, {**data, schema.PATIENT_SEMI_AXES: data[schema.PATIENT_SEMI_AXES] * 0.8})  # a smaller head
    for extra in ([], ["--task", "task1"]):
        assert main(["collisions", str(slim), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"{slim}: {schema.PATIENT_SEMI_AXES}" in err[0], extra
    low = tmp_path / "low_margin.npz"
    save_npz(low, {**data, schema.PATIENT_MARGIN: np.array(1e-4)})  # a margin lowered below the 5 mm one
    assert main(["collisions", str(low)]) == 2
    assert f"{low}: {schema.PATIENT_MARGIN}" in capsys.readouterr().err
    assert main(["collisions", str(slim), "--stride", "8", "--override-robot"]) == 4  # judged with task1's head
    out = capsys.readouterr().out
    assert out.startswith("patient overridden: judged with the default [patient]")
    assert arm_head_printed(out) < 0.0


def secret_mesh(folder):
    secret = folder / "secret.stl"
    secret.write_text(
        "solid SECRET_MARKER_5150\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 0.01 0 0\n"
        "   vertex 0 0.01 0\n  endloop\n endfacet\nendsolid SECRET_MARKER_5150\n"
    )
    urdf = re.sub(
        r"(<visual[^>]*>.*?<geometry>)\s*<[^/]*?/>",
        lambda m: m.group(1) + f'<mesh filename="{secret}"/>',
        default_urdf_path().read_text(),
        flags=re.S,
    )
    return secret, urdf


def embedded_files(page):
    """The bytes of every mesh file a saved page embeds."""
    out = b""
    for node in read_static_html(page).values():
        for geometry in (node["object"] or {}).get("geometries", []):
            if geometry.get("type") == "_meshfile":
                out += bytes(np.asarray(geometry["data"], dtype=np.uint8))
    return out


@pytest.mark.subprocess
def test_view_never_embeds_a_file_the_result_names(checked_run, tmp_path, capsys):
    _, run, data = checked_run
    secret, urdf = secret_mesh(tmp_path)
    (tmp_path / "secret.urdf").write_text(urdf)
    # the control: a robot whose visuals are the secret mesh, named by the user, embeds it
    control = tmp_path / "control.html"
    args = ["--path-points", "20", "--fps", "2", "--no-collisions"]
    assert (
        main(["view", str(run), "--urdf", str(tmp_path / "secret.urdf"), "--override-robot", "--html", str(control), *args]) == 0
    )
    assert b"SECRET_MARKER_5150" in embedded_files(control)
    # a result that records that robot (and its folder): refused, then judged with the named robot, never reading it
    planted = tmp_path / "planted.npz"
    save_npz(planted, with_robot(data, urdf, **{schema.ROBOT_PACKAGE_DIRS: np.array([str(tmp_path)])}))
    page = tmp_path / "page.html"
    capsys.readouterr()
    assert main(["view", str(planted), "--html", str(page), *args]) == 2
    assert not page.exists() and schema.ROBOT_SHA256 in capsys.readouterr().err
    assert main(["view", str(planted), "--override-robot", "--html", str(page), *args]) == 0
    assert b"SECRET_MARKER_5150" not in embedded_files(page) and b"SECRET_MARKER_5150" not in page.read_bytes()
    assert "robot overridden" in capsys.readouterr().out


def trajectory(data, folder):
    """A bare trajectory of the default robot (every 8th sample of the run), as another planner would write it."""
    path = folder / "traj.npz"
    keep = {k: data[k] for k in schema.PROVENANCE}
    save_npz(path, {schema.KIND: np.array("trajectory"), schema.T: data[schema.T][::8], schema.Q: data[schema.Q][::8], **keep})
    return path


def test_a_trajectory_without_a_patient_is_not_called_ok(checked_run, tmp_path, capsys):
    _, _, data = checked_run
    traj = trajectory(data, tmp_path)
    capsys.readouterr()
    assert main(["collisions", str(traj)]) == 0
    out = capsys.readouterr().out
    assert "patient: NOT CHECKED" in out and "arm_head" not in out
    verdict = next(line for line in out.splitlines() if line.startswith("verdict: "))
    assert verdict.startswith("verdict: incomplete: the patient was not checked")
    assert "not checked: arm-head" in out
    # --task places the task's patient: the arm is inside the head, as the oracle says
    assert main(["collisions", str(traj), "--task", "task1"]) == 4
    out = capsys.readouterr().out
    assert "patient: task1's [patient] (--task task1)" in out
    patient = [data[k] for k in (schema.PATIENT_CENTRE, schema.PATIENT_ROTATION, schema.PATIENT_SEMI_AXES)]
    oracle = arm_head_oracle(default_urdf_path().read_text(), data[schema.Q][::8], *patient)
    assert arm_head_printed(out) == pytest.approx(oracle, rel=6e-4, abs=5e-7)
    assert "verdict: unsafe: arm-head" in out


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory):
    """A constrained Task 2 at 100 Hz with four joints locked: stuck after 0.5 s (exit 3), a few dozen samples kept."""
    folder = tmp_path_factory.mktemp("stopped")
    run = folder / "stop.npz"
    argv = ["ik", "task2", "--rate", "100", "--formulation", "constrained", "--lock", "joint1", "joint2", "joint3", "joint4"]
    assert main([*argv, "-o", str(run), "--quiet"]) == 3
    data = load(run)
    assert data[schema.T].shape[0] < data[schema.TASK_T].shape[0]  # partial: the run's arrays are the kept samples
    assert data[schema.SPEED_SCALE].shape == data[schema.T].shape  # alpha, the path speed, one per kept sample
    return folder, run, data


def test_a_stopped_run_opens_in_collisions_and_plot(stopped_run, tmp_path, capsys):
    _, run, data = stopped_run
    capsys.readouterr()
    assert main(["collisions", str(run)]) == 0
    out = capsys.readouterr().out
    assert "verdict: stopped: stuck" in out
    head = PatientModel.for_cone(Cone.from_arrays(data))  # the default [patient] at the recorded cavity
    oracle = arm_head_oracle(str(data[schema.ROBOT_URDF]), data[schema.Q], head.centre, head.rotation, head.semi_axes)
    assert arm_head_printed(out) == pytest.approx(oracle, rel=6e-4, abs=5e-7)
    assert main(["plot", str(run), "-o", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "errors.png").stat().st_size > 0


@pytest.mark.subprocess
def test_a_stopped_run_opens_in_view(stopped_run, tmp_path):
    _, run, data = stopped_run
    page = tmp_path / "stop.html"
    assert main(["view", str(run), "--html", str(page), "--path-points", "1000"]) == 0
    achieved = read_static_html(page)["robosculpt/paths/achieved"]["object"]["geometries"][0]["data"]["attributes"]
    assert np.asarray(achieved["position"]["array"]).size == 3 * data[schema.T].shape[0]  # every kept sample drawn
