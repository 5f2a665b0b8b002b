"""Any robot, any redesign: provenance in every result, a result judged with the robot named, N joints outside the solver."""

import hashlib
import json

import numpy as np
import pytest

from robosculpt import schema
from robosculpt._resources import default_urdf_path, preset_path
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.io import save_npz
from robosculpt.model import Robot, measures_batch
from robosculpt.model.provenance import RobotRecord
from robosculpt.view import read_static_html

D3_VARIANT = ["--joint", "joint3", "--xyz", "0", "0.13", "0"]  # d3 = 0.13 m (joint3's origin is Rx(-pi/2) Tz(d3))


def short_task(folder, seconds=2.0):
    path = folder / "short.toml"
    text = preset_path("task1").read_text().replace("duration = 60.0", f"duration = {seconds}")
    path.write_text(text.replace("turns = 10", "turns = 2"))  # a slow path: the short task stays trackable
    return path


@pytest.fixture(scope="module")
def variant_run(tmp_path_factory):
    """``urdf edit`` of joint3, then ``ik --urdf variant --check-collisions``: the redesign route of the issue."""
    folder = tmp_path_factory.mktemp("variant")
    variant = folder / "d3.urdf"
    assert main(["urdf", "edit", str(default_urdf_path()), *D3_VARIANT, "-o", str(variant)]) == 0
    run = folder / "r.npz"
    status = main(["ik", str(short_task(folder)), "--urdf", str(variant), "--check-collisions", "-o", str(run), "--quiet"])
    assert status in (0, 4)
    with np.load(run) as z:
        data = {k: z[k] for k in z.files}
    return folder, variant, run, data


def test_every_result_records_its_robot(tmp_path, variant_run):
    _, variant, _, run = variant_run
    text = variant.read_text()
    assert str(run[schema.ROBOT_URDF]) == text
    assert str(run[schema.ROBOT_SHA256]) == hashlib.sha256(variant.read_bytes()).hexdigest()
    assert str(run[schema.ROBOT_TOOL_FRAME]) == "tool"
    assert str(run[schema.VERSION]) == __import__("robosculpt").__version__
    assert_stack_versions(run[schema.SOFTWARE_VERSIONS].tolist())
    assert run[schema.PATIENT_SEMI_AXES].tolist() == [0.08, 0.10, 0.12]  # the patient it was checked against
    default_sha = hashlib.sha256(default_urdf_path().read_bytes()).hexdigest()
    task = short_task(tmp_path)
    outputs = {
        "task": ["task", str(task), "-o", str(tmp_path / "t.npz")],
        "map": ["manipulability", "--samples", "4096", "--workers", "1", "-o", str(tmp_path / "m.npz"), "--quiet"],
        "placement": ["placement", "--task", str(task), "-o", str(tmp_path / "p.npz")],
    }
    for kind, argv in outputs.items():
        assert main(argv) == 0, kind
        with np.load(argv[argv.index("-o") + 1]) as z:
            assert str(z[schema.KIND]) == kind
            assert str(z[schema.ROBOT_SHA256]) == default_sha, kind
            assert_stack_versions(z[schema.SOFTWARE_VERSIONS].tolist())


def test_summary_json_records_robot_and_patient(tmp_path):
    out = tmp_path / "rep"
    assert main(["report", str(short_task(tmp_path, 1.0)), "-o", str(out), "--quiet", "--no-collisions"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robot"]["sha256"] == hashlib.sha256(default_urdf_path().read_bytes()).hexdigest()
    assert summary["robot"]["urdf"] == default_urdf_path().read_text()
    assert_stack_versions(summary["robot"]["software_versions"])


def assert_stack_versions(recorded):
    """The numerical stack's versions, as each module reports its own (not as the package's metadata look-up)."""
    import coal
    import daqp  # noqa: F401  (no __version__: its distribution's metadata is the only record)
    import numba
    import pinocchio
    import scipy

    want = {"robosculpt": __import__("robosculpt").__version__, "numpy": np.__version__, "scipy": scipy.__version__}
    want |= {"pin": pinocchio.__version__, "coal": coal.__version__, "numba": numba.__version__}
    got = dict(line.split(" ", 1) for line in recorded)
    assert list(got) == ["robosculpt", "numpy", "scipy", "pin", "coal", "numba", "daqp"]
    for name, version in want.items():
        assert got[name] == version, name
    assert got["daqp"][0].isdigit()


def test_collisions_judge_with_the_named_robot(variant_run, capsys):
    folder, variant, run, data = variant_run
    capsys.readouterr()
    # the file records the variant; judged with the default RoBoSculpt (nothing named), it is refused with both hashes
    assert main(["collisions", str(run), "--stride", "8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    sha_variant = hashlib.sha256(variant.read_bytes()).hexdigest()[:12]
    sha_default = hashlib.sha256(default_urdf_path().read_bytes()).hexdigest()[:12]
    assert len(err) == 1 and sha_variant in err[0] and sha_default in err[0] and "--override-robot" in err[0]
    assert f"{run}: {schema.ROBOT_SHA256}" in err[0]
    # named: the same distances as ik --check-collisions computed with it
    status = main(["collisions", str(run), "--stride", "8", "--urdf", str(variant)])
    out = capsys.readouterr().out
    head = float(out.split("arm_head")[1].split()[1])
    assert head == pytest.approx(float(np.min(data[schema.min_distance("arm_head")])), abs=5e-7)
    assert status == (0 if head >= 0.005 else 4)
    main(["collisions", str(run), "--stride", "8", "--override-robot"])
    out = capsys.readouterr().out
    assert out.startswith("robot overridden:")
    assert float(out.split("arm_head")[1].split()[1]) != pytest.approx(head, abs=1e-4)


@pytest.mark.subprocess
def test_view_draws_the_named_variant(variant_run):
    folder, variant, run, data = variant_run
    page = folder / "v.html"
    assert main(["view", str(run), "--urdf", str(variant), "--html", str(page), "--no-collisions", "--path-points", "50"]) == 0
    nodes = read_static_html(page)
    achieved = nodes["robosculpt/paths/achieved"]["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    achieved = np.asarray(achieved, dtype=float).reshape(-1, 3)
    q = data[schema.Q]
    ks = np.unique(np.r_[np.arange(0, q.shape[0], -(-q.shape[0] // 50)), q.shape[0] - 1])
    fk_variant = np.array([Robot.from_urdf(variant).fk(q[k])[:3, 3] for k in ks])
    fk_default = np.array([Robot.default().fk(q[k])[:3, 3] for k in ks])
    assert np.abs(achieved - fk_variant).max() < 1e-6  # float32 in the page
    assert np.abs(achieved - fk_default).max() > 0.01


@pytest.mark.parametrize("name, joints, tool", [("ur5", 6, "tool0"), ("panda", 9, "panda_hand_tcp")])
def test_example_robot_data_model_and_manipulability(tmp_path, capsys, name, joints, tool):
    import example_robot_data as erd
    import pinocchio as pin

    assert main(["model", "--robot", name]) == 0
    out = capsys.readouterr().out
    assert f"joints: {joints}, tool frame: {tool}" in out
    out_map = tmp_path / "m.npz"
    assert main(["manipulability", "--robot", name, "--samples", "4096", "--workers", "1", "-o", str(out_map), "--quiet"]) == 0
    with np.load(out_map) as z:
        q, mu1, jac = z["q"], z["mu1"], str(z["jacobian"])
    assert jac == "geometric" and q.shape == (4096, joints)
    ref = erd.load(name).model  # an independent load of the same robot
    data = ref.createData()
    fid = ref.getFrameId(tool)
    for k in (0, 1000, 4095):
        J = pin.computeFrameJacobian(ref, data, q[k], fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        assert mu1[k] == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-8)


@pytest.mark.subprocess
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_example_robot_data_collisions_and_view(tmp_path, capsys, name):
    robot = Robot.from_example_robot_data(name)
    t = np.linspace(0.0, 1.0, 11)
    q = np.clip(robot.q_mid + 0.3 * np.sin(t)[:, None], robot.limits.lower, robot.limits.upper)
    traj = tmp_path / "traj.npz"
    save_npz(traj, {schema.T: t, schema.Q: q, **RobotRecord.of(robot).arrays()})
    assert main(["collisions", str(traj)]) == 2  # judged with the default RoBoSculpt: another robot, refused
    capsys.readouterr()
    assert main(["collisions", str(traj), "--robot", name]) in (0, 4)
    out = capsys.readouterr().out
    assert "self" in out and "arm_head" not in out and "patient: NOT CHECKED" in out  # a bare trajectory has no patient
    assert main(["view", str(traj), "--robot", name, "--html", str(tmp_path / "v.html")]) == 0
    nodes = read_static_html(tmp_path / "v.html")
    assert any(path.startswith("robosculpt/arm/visuals/") for path in nodes)
    assert "robosculpt/cavity/cone" not in nodes


def test_yoshikawa_measure_for_fewer_joints_than_rows():
    """mu1 = sqrt(det(J J^T)): 0 for a 3-joint arm over the full pose, the product of sigma over position rows."""
    rng = np.random.default_rng(4)
    J = rng.normal(size=(5, 6, 3))
    full = measures_batch(J, "geometric", "full")
    assert np.all(full.mu1 == 0.0)
    pos = measures_batch(J, "geometric", "position")
    Jp = J[:, :3, :]
    assert np.allclose(pos.mu1, np.sqrt(np.linalg.det(Jp @ np.swapaxes(Jp, 1, 2))), rtol=1e-12)
    ori = measures_batch(J, "geometric", "orientation")
    Jo = J[:, 3:, :]
    assert np.allclose(ori.mu1, np.abs(np.linalg.det(Jo)), rtol=1e-12)


def test_frame_poses_refuses_unknown_names(robot):
    with pytest.raises(InvalidInput, match="no such frame"):
        robot.frame_poses(robot.q_mid, ["tool", "nosuch"])
