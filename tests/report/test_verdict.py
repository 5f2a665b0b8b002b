"""One verdict at the top of a report and its summary.json, judged against distances recomputed independently.

The oracles: the arm-head distance from coal on Pinocchio's own collision model at the written q
(tests/oracles/distances.py), the tool axis and frame 6 from Pinocchio's own forward kinematics.
"""

import json

import numpy as np
import pinocchio as pin
import pytest
from oracles.distances import arm_head_oracle

from robosculpt import schema
from robosculpt._resources import default_urdf_path, preset_path
from robosculpt.cli import main
from robosculpt.task import load_spec

STRIDE = 8  # the report's collision stride


def short_task(folder, name="task1", seconds=6.0, rate=100.0):
    """A preset shortened to ``seconds`` and sampled at ``rate`` (a file: report takes no --rate)."""
    text = preset_path(name).read_text()
    spec = load_spec(name)
    text = text.replace(f"duration = {spec.path.duration}", f"duration = {seconds}")
    text = "\n".join(f"rate = {rate}" if line.startswith("rate = ") else line for line in text.splitlines())
    path = folder / f"{name}_short.toml"
    path.write_text(text + "\n")
    return path


def load(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def report(folder, task, *extra):
    out = folder / "rep"
    status = main(["report", str(task), "-o", str(out), "--quiet", "--fps", "2", "--path-points", "200", *extra])
    return status, json.loads((out / "summary.json").read_text()), load(out / "run.npz"), (out / "index.html").read_text()


def checked_rows(q):
    n = q.shape[0]
    return q[np.unique(np.r_[np.arange(0, n, STRIDE), n - 1])]


def verdict_against_oracle(summary, run):
    """The verdict's arm-head check and status against coal's distances at the written q."""
    head = [run[k] for k in (schema.PATIENT_CENTRE, schema.PATIENT_ROTATION, schema.PATIENT_SEMI_AXES)]
    oracle = arm_head_oracle(default_urdf_path().read_text(), checked_rows(run[schema.Q]), *head)
    check = next(c for c in summary["verdict"]["checks"] if c["name"] == "arm-head")
    assert check["value_m"] == pytest.approx(oracle, abs=1e-6)  # coal's GJK tolerance on the ellipsoid
    assert check["ok"] == (oracle >= 0.005)
    return oracle


def test_the_thesis_report_begins_with_unsafe_and_lists_what_did_not_run(tmp_path, capsys):
    task = short_task(tmp_path, seconds=12.0)  # the same path, faster: link 5 enters the head
    status, summary, run, index = report(tmp_path, task)
    assert next(iter(summary)) == "verdict"
    oracle = verdict_against_oracle(summary, run)
    assert oracle < 0.005
    assert status == 4 and summary["verdict"]["status"] == "unsafe"
    reason = summary["verdict"]["reason"]
    assert reason.startswith("arm-head") and "below the 5 mm margin" in reason and "first at t = " in reason
    assert f"{oracle * 1e3:.3g} mm" in reason
    not_run = {c["name"] for c in summary["verdict"]["not_run"]}
    assert not_run == {"arm-table", "critical structures", "shaft clearance", "overcut"}
    ran = {c["name"] for c in summary["verdict"]["checks"]}
    assert ran == {"arm-head", "self", "rim clearance"}
    rim = next(c for c in summary["verdict"]["checks"] if c["name"] == "rim clearance")
    assert rim["value_m"] == pytest.approx(float(run[schema.EDGE_CLEARANCE].min()), abs=1e-12)
    assert summary["formulation"] == {"name": "augmented"}
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].split()[0] == "VERDICT" and "unsafe: arm-head" in printed[0]
    assert index.index("VERDICT") < index.index("task / integrator")


def test_a_constrained_report_reports_its_freed_rows_and_formulation(tmp_path, capsys):
    task = short_task(tmp_path, seconds=4.0)
    status, summary, run, _ = report(
        tmp_path, task, "--formulation", "constrained", "--rows", "axis", "--clearance", "inequality"
    )
    oracle = verdict_against_oracle(summary, run)
    assert summary["verdict"]["status"] == ("safe" if oracle >= 0.005 else "unsafe")
    assert status == (0 if oracle >= 0.005 else 4)
    f = summary["formulation"]
    assert (f["name"], f["rows"], f["clearance"], f["collisions"]) == ("constrained", "axis", "inequality", True)
    assert summary["free"] == ["orientation about the tool axis", "prismatic set-point"]
    # the freed degrees of freedom are not errors: no orientation or prismatic error, the axis and sphere instead
    for key in ("max_err_ori_rad", "t_max_err_ori_s", "max_err_prismatic_m"):
        assert key not in summary
    printed = capsys.readouterr().out
    assert "max orientation error" not in printed and "max prismatic error" not in printed
    model = pin.buildModelFromUrdf(str(default_urdf_path()))
    data = model.createData()
    tool, frame6 = model.getFrameId("tool"), model.getFrameId("frame6")
    spec = load_spec(task)
    cone = spec.cone
    axis_err, sphere = [], []
    Rd = run[schema.R]
    for k, q in enumerate(run[schema.Q]):
        pin.framesForwardKinematics(model, data, q)
        z = data.oMf[tool].rotation[:, 2]
        # the desired axis at the path time: the sampled task's rotation, interpolated on SO(3) between samples
        x = run[schema.PATH_TIME][k] * spec.rate
        i = min(int(np.floor(x + 1e-9)), len(Rd) - 1)
        f = x - i if i < len(Rd) - 1 else 0.0
        R = Rd[i] if f < 1e-9 else Rd[i] @ pin.exp3(f * pin.log3(Rd[i].T @ Rd[i + 1]))
        axis_err.append(np.arccos(np.clip(z @ R[:, 2], -1.0, 1.0)))
        sphere.append(np.linalg.norm(data.oMf[frame6].translation - cone.origin) - cone.sphere_radius)
    assert summary["max_err_axis_rad"] == pytest.approx(max(axis_err), rel=1e-5, abs=1e-9)
    assert summary["min_sphere_clearance_m"] == pytest.approx(min(sphere), abs=1e-12)
    assert min(sphere) >= -1e-9  # frame 6 kept outside s_cl
    assert "max tool-axis error" in printed and "min distance outside s_cl" in printed


def test_a_stopped_report_says_stopped_and_why(tmp_path):
    task = short_task(tmp_path, "task2", seconds=3.0)
    status, summary, run, _ = report(
        tmp_path, task, "--formulation", "constrained", "--lock", "joint1", "joint2", "joint3", "joint4"
    )
    assert status == 3 and summary["verdict"]["status"] == "stopped"
    assert summary["verdict"]["reason"].startswith("stuck")
    assert summary["formulation"]["locked"] == {"joint1": None, "joint2": None, "joint3": None, "joint4": None}
    verdict_against_oracle(summary, run)


@pytest.mark.slow
def test_a_mesh_report_carries_the_clearances_and_coverage_task_prints(tmp_path, capsys):
    """The shipped mastoid in 4 mm layers: the report's clearances are those of `robosculpt task`, and its verdict
    covers them; the critical clearance agrees with trimesh's exact distance to the nerve at its worst sample."""
    import trimesh

    folder = preset_path("mastoid").parent
    text = preset_path("mastoid").read_text().replace("layer_depth = 0.001", "layer_depth = 0.004")
    task = tmp_path / "m4.toml"
    task.write_text(text.replace('file = "mastoid/', f'file = "{folder.as_posix()}/mastoid/'))
    assert main(["task", str(task), "-o", str(tmp_path / "t.npz")]) == 0
    printed = dict(line.strip().split("  ", 1) for line in capsys.readouterr().out.splitlines() if "  " in line.strip())
    status, summary, run, index = report(tmp_path, task)
    mesh = summary["mesh_task"]
    assert f"{mesh['min_shaft_clearance_m']:.6g} m" in printed["min shaft clearance"]
    assert f"{mesh['min_critical_clearance_m']:.6g} m" in printed["min critical clearance"]
    assert f"{mesh['coverage']:.1%}" in printed["volume within the burr's reach"]
    assert f"{mesh['min_rim_clearance_m']:.6g} m" in printed["min edge clearance d_cl"]
    checks = {c["name"]: c for c in summary["verdict"]["checks"]}
    assert {"critical structures", "shaft clearance", "rim clearance", "arm-head", "self"} <= set(checks)
    assert checks["critical structures"]["value_m"] == pytest.approx(mesh["min_critical_clearance_m"], abs=1e-15)
    assert checks["shaft clearance"]["value_m"] == pytest.approx(mesh["min_shaft_clearance_m"], abs=1e-15)
    assert summary["verdict"]["status"] == ("safe" if verdict_against_oracle(summary, run) >= 0.005 else "unsafe")
    # the oracle: trimesh's exact distance from the worst sample's burr and shaft to the nerve, less radii and margin
    spec = load_spec(task)
    nerve = spec.cavity.critical[0]
    k = int(np.argmin(run[schema.CRITICAL_CLEARANCE]))
    lam = np.linspace(spec.tool.burr_radius, spec.tool.shaft_length, 61)
    shaft = run[schema.P][k] - lam[:, None] * run[schema.R][k][:, 2]
    mesh_n = nerve.trimesh()
    exact = min(
        -trimesh.proximity.signed_distance(mesh_n, run[schema.P][k : k + 1])[0] - spec.tool.burr_radius,
        float((-trimesh.proximity.signed_distance(mesh_n, shaft)).min()) - spec.tool.shaft_radius,
    )
    assert checks["critical structures"]["value_m"] == pytest.approx(exact - nerve.margin, abs=3.5e-4)
    assert "min critical clearance" in index and "volume within the burr" in index
    # a mesh task's planning is its own stage of the time split, before the IK (issue 24's goal)
    assert list(summary["seconds"])[:2] == ["planning", "IK"] and summary["seconds"]["planning"] > 0
