"""``robosculpt placement`` (the thesis pair and a searched grid) and ``plot PLACEMENT.npz``.

Runs are kept short with Task 1 over 4 s (the preset's text with ``duration = 4.0``, ``--task FILE``).

Oracles, outside the placement code:

* the IK rerun directly, ``robosculpt.ik.run_spec`` on ``spec.with_cone(origin=..., rotation=...)``
  (Test 2 = Task 1's cone moved by (-0.03, 0, +0.05) m, section 6.1.1);
* mu1 = |det J_aug| = prod of J_aug's singular values, by numpy from ``robot.jacobian_augmented(q)``
  at a few samples of the rerun; |qdot| by numpy from the rerun's rates;
* tilted rotations R_s Rx(a) written out by hand;
* whether a placement is rejected for collisions: the arm-head distance by ``coal.distance``
  (link geometry from ``pinocchio.buildGeomFromUrdf``, the head ellipsoid placed as documented,
  GJK warm-started per pair along the checked samples as in test_ik_collisions.py);
* the figure's pixel size from its PNG header (8 x 6 in at 110 dpi).
"""

import re
import struct

import coal
import numpy as np
import pinocchio as pin
import pytest

from robosculpt import ik
from robosculpt._resources import default_urdf_path, preset_path
from robosculpt.cli import main
from robosculpt.errors import RobosculptError
from robosculpt.task import load_spec

TEST2_OFFSET = np.array([-0.03, 0.0, 0.05])
ROW = re.compile(r"^(?P<label>.{22}) \((?P<origin>[^)]*)\)\s+(?P<rest>.*)$")
#: A smaller head with a 0.5 mm margin: some placements pass, some do not (link 5 grazes the head).
PATIENT = {"semi_axes": [0.06, 0.06, 0.05], "margin": 0.0005}
ORIGINS = [(-0.15, 0.0, 0.15), (-0.18, 0.0, 0.2), (-0.12, 0.0, 0.18), (-0.10, 0.0, 0.12), (0.6, 0.0, 0.3)]
TILTS = [0.0, 0.1]


def short_task(folder, patient=None):
    text = preset_path("task1").read_text()
    assert "duration = 60.0" in text
    text = text.replace("duration = 60.0", "duration = 4.0")
    if patient:
        text += "\n[patient]\n" + "".join(f"{k} = {v!r}\n" for k, v in patient.items())
    path = folder / ("short_patient.toml" if patient else "short.toml")
    path.write_text(text)
    return path


def cli(argv, folder, monkeypatch, capsys):
    monkeypatch.chdir(folder)
    capsys.readouterr()
    status = main([str(a) for a in argv])
    return status, capsys.readouterr().out.splitlines()


def load(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rerun(robot, spec, origin, rotation):
    """The IK of the moved task, run directly."""
    moved = spec.with_cone(origin=np.asarray(origin, float), rotation=rotation)
    res = ik.run_spec(robot, moved).result
    assert res.ok
    return res


def check_measures(robot, data, i, res):
    """t_i, mu1_i, qdot_norm_i of the file against the rerun, mu1 recomputed with numpy at a few samples."""
    np.testing.assert_array_equal(data[f"t_{i}"], res.t)
    mu1 = data[f"mu1_{i}"]
    assert mu1.shape == res.t.shape
    for k in np.linspace(0, res.n - 1, 7).astype(int):
        Ja = robot.jacobian_augmented(res.q[k])
        s = np.linalg.svd(Ja, compute_uv=False)
        assert mu1[k] == pytest.approx(np.prod(s), rel=1e-12)
        assert mu1[k] == pytest.approx(abs(np.linalg.det(Ja)), rel=1e-9)
    np.testing.assert_allclose(data[f"qdot_norm_{i}"], np.sqrt((res.qdot**2).sum(axis=1)), rtol=1e-14, atol=0)


def parse_row(line):
    m = ROW.match(line)
    assert m, line
    origin = tuple(float(x) for x in m["origin"].split(","))
    return m["label"].strip(), origin, m["rest"]


def g4(x):
    return f"{x:.4g}"


# ---------------------------------------------------------------- the thesis pair
@pytest.fixture(scope="module")
def pair_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("placement")
    return folder, short_task(folder)


def test_thesis_pair(robot, pair_run, monkeypatch, capsys):
    folder, task = pair_run
    status, lines = cli(["placement", "--task", task, "-o", "place.npz"], folder, monkeypatch, capsys)
    assert status == 0
    spec = load_spec(task)
    o1 = spec.cone.origin
    origins = [o1, o1 + TEST2_OFFSET]
    np.testing.assert_allclose(origins[1], [-0.18, 0.0, 0.2], atol=1e-15)
    runs = [rerun(robot, spec, o, spec.cone.rotation) for o in origins]

    data = load(folder / "place.npz")
    assert str(data["result_kind"]) == "placement"
    assert data["labels"].tolist() == ["Test 1", "Test 2"]
    for i, (o, res) in enumerate(zip(origins, runs, strict=True)):
        np.testing.assert_array_equal(data[f"origin_{i}"], o)
        check_measures(robot, data, i, res)

    assert lines[0].split() == ["placement", "origin", "(m)", "min", "mu1", "mean", "mu1", "mean", "|qdot|"]
    for line, label, o, res in zip(lines[1:3], ["Test 1", "Test 2"], origins, runs, strict=True):
        got_label, got_origin, rest = parse_row(line)
        assert got_label == label
        np.testing.assert_allclose(got_origin, o, atol=5e-4)
        qn = np.linalg.norm(res.qdot, axis=1)
        assert rest.split() == [g4(res.manipulability.min()), g4(res.manipulability.mean()), g4(qn.mean())]
    best_mu = ["Test 1", "Test 2"][int(np.argmax([r.manipulability.mean() for r in runs]))]
    best_q = ["Test 1", "Test 2"][int(np.argmin([np.linalg.norm(r.qdot, axis=1).mean() for r in runs]))]
    assert lines[3] == f"higher manipulability: {best_mu}; lower joint effort: {best_q}"
    assert lines[4] == "wrote place.npz"
    assert len(lines) == 5


def png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_plot_placement_file(pair_run, monkeypatch, capsys):
    folder, task = pair_run
    if not (folder / "place.npz").exists():
        assert cli(["placement", "--task", task, "-o", "place.npz"], folder, monkeypatch, capsys)[0] == 0
    status, lines = cli(["plot", "place.npz", "-o", "figs"], folder, monkeypatch, capsys)
    assert status == 0
    png, pdf = folder / "figs" / "placement_comparison.png", folder / "figs" / "placement_comparison.pdf"
    assert lines == [f"wrote {png.relative_to(folder)}", f"wrote {pdf.relative_to(folder)}"]
    assert png_size(png) == (880, 660)  # figsize (8, 6) in at 110 dpi
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 1000
    assert sorted(p.name for p in (folder / "figs").iterdir()) == ["placement_comparison.pdf", "placement_comparison.png"]


# ---------------------------------------------------------------- a searched grid with collision checks
class ArmHeadDistance:
    """min over the arm's links (not the tool link7) of coal.distance to the head, warm-started per link."""

    def __init__(self, robot, cone):
        self.robot = robot
        self.gm = pin.buildGeomFromUrdf(robot.model, str(default_urdf_path()), pin.GeometryType.COLLISION)
        self.gd = pin.GeometryData(self.gm)
        axes = np.array(PATIENT["semi_axes"])
        z = cone.rotation[:, 2]
        centre = cone.origin + cone.section_depth * z - axes[2] * z  # o_b - c z_s
        self.head = coal.Ellipsoid(*axes), coal.Transform3s(cone.rotation, centre)
        self.links = [i for i, g in enumerate(self.gm.geometryObjects) if not g.name.startswith("link7")]
        self.cache = {}

    def __call__(self, q):
        pin.forwardKinematics(self.robot.model, self.robot.data, q)
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, self.gm, self.gd)
        best, name = np.inf, ""
        for i in self.links:
            M = self.gd.oMg[i]
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            req.gjk_initial_guess = coal.GJKInitialGuess.CachedGuess
            if i in self.cache:
                req.cached_gjk_guess, req.cached_support_func_guess = self.cache[i]
            d = coal.distance(
                self.gm.geometryObjects[i].geometry, coal.Transform3s(M.rotation, M.translation), *self.head, req, res
            )
            self.cache[i] = (res.cached_gjk_guess.copy(), res.cached_support_func_guess.copy())
            if d < best:
                best, name = d, self.gm.geometryObjects[i].name
        return best, name


def min_arm_head(robot, cone, res, stride=8):
    """Arm-head distances at every ``stride``-th sample and the last (as the run checks), and the closest links."""
    rows = np.unique(np.r_[np.arange(0, res.n, stride), res.n - 1])
    oracle = ArmHeadDistance(robot, cone)
    d, names = zip(*(oracle(res.q[k]) for k in rows), strict=True)
    return np.array(d), res.t[rows], list(names)


@pytest.fixture(scope="module")
def expected_search(robot, tmp_path_factory):
    """Per (origin, tilt): None (unreachable), or the rerun and its arm-head distances."""
    folder = tmp_path_factory.mktemp("search")
    task = short_task(folder, PATIENT)
    spec = load_spec(task)
    out = {}
    for i, o in enumerate(ORIGINS):
        for j, a in enumerate(TILTS):
            R = spec.cone.rotation @ rot_x(a)
            moved = spec.with_cone(origin=np.array(o), rotation=R)
            try:
                res = ik.run_spec(robot, moved).result
            except RobosculptError as exc:
                out[(i, j)] = {"origin": np.array(o), "error": exc}
                continue
            assert res.ok
            d, t, names = min_arm_head(robot, moved.cone, res)
            out[(i, j)] = {"origin": np.array(o), "R": R, "res": res, "d": d, "t": t, "names": names}
    return folder, task, out


def test_search_with_collision_checks(robot, expected_search, monkeypatch, capsys):
    folder, task, expect = expected_search
    argv = ["placement", "--task", task, "--origins", *[x for o in ORIGINS for x in o], "--tilts", *TILTS]
    status, lines = cli([*argv, "--check-collisions", "-o", "search.npz"], folder, monkeypatch, capsys)
    assert status == 0
    margin = PATIENT["margin"]
    feasible = {k: e for k, e in expect.items() if "res" in e and e["d"].min() >= margin}
    collides = {k: e for k, e in expect.items() if "res" in e and e["d"].min() < margin}
    unreachable = {k: e for k, e in expect.items() if "res" not in e}
    assert feasible and collides and unreachable  # the scenario mixes all three
    # ranking: feasible by (min mu1, mean mu1), best first; then the rejected, in grid order
    ranked = sorted(
        feasible, key=lambda k: (feasible[k]["res"].manipulability.min(), feasible[k]["res"].manipulability.mean()), reverse=True
    )
    order = ranked + [k for k in expect if k not in feasible]
    labels = [f"origin {i}, rotation {j}" for i, j in order]

    data = load(folder / "search.npz")
    assert str(data["result_kind"]) == "placement"
    assert data["labels"].tolist() == labels
    assert len(lines) == 3 + len(order) and lines[-1] == "wrote search.npz"
    best_mu = max(feasible, key=lambda k: feasible[k]["res"].manipulability.mean())
    best_q = min(feasible, key=lambda k: np.linalg.norm(feasible[k]["res"].qdot, axis=1).mean())
    label_of = dict(zip(order, labels, strict=True))
    assert lines[-2] == f"higher manipulability: {label_of[best_mu]}; lower joint effort: {label_of[best_q]}"
    for n, (key, line) in enumerate(zip(order, lines[1:-2], strict=True)):
        e = expect[key]
        label, origin, rest = parse_row(line)
        assert label == labels[n]
        np.testing.assert_array_equal(data[f"origin_{n}"], e["origin"])
        np.testing.assert_allclose(origin, e["origin"], atol=5e-4)
        if key in feasible:
            res = e["res"]
            assert rest.split() == [
                g4(res.manipulability.min()),
                g4(res.manipulability.mean()),
                g4(np.linalg.norm(res.qdot, axis=1).mean()),
            ]
            check_measures(robot, data, n, res)
            continue
        for name in ("t", "mu1", "qdot_norm"):
            assert f"{name}_{n}" not in data, f"rejected placement {label} has {name}_{n}"
        assert rest.startswith("rejected: ")
        if key in collides:  # the reason names the group, and the oracle's distance, time and link
            d, t = e["d"], e["t"]
            k = int(np.argmin(d))
            first = t[np.flatnonzero(d < margin)[0]]
            assert rest == (
                f"rejected: collision margin violated (arm_head, margin {margin:g} m): {d[k]: .4g} m at t = {t[k]:.4g} s "
                f"({e['names'][k]} - head); VIOLATED, first at t = {first:.6g} s"
            )
        else:
            assert type(e["error"]).__name__ in rest  # e.g. ConvergenceError: the initial pose is not reached


def test_plot_of_all_rejected_placements_fails_clearly(tmp_path, monkeypatch, capsys):
    """Task 1's own cone with the default head: link 5 enters the 5 mm margin, so nothing is left to plot."""
    task = short_task(tmp_path)
    argv = ["placement", "--task", task, "--origins", -0.15, 0, 0.15, "--check-collisions", "-o", "rejected.npz"]
    status, lines = cli(argv, tmp_path, monkeypatch, capsys)
    assert status == 0
    label, _, rest = parse_row(lines[1])
    assert label == "origin 0, rotation 0" and rest.startswith("rejected: collision margin violated (arm_head, margin 0.005 m)")
    data = load(tmp_path / "rejected.npz")
    assert data["labels"].tolist() == ["origin 0, rotation 0"] and "origin_0" in data
    assert not [k for k in data if re.fullmatch(r"(t|mu1|qdot_norm)_\d+", k)]  # a rejected placement has no run
    status = main(["plot", "rejected.npz", "-o", "figs"])
    assert status == 2
    assert "every placement was rejected" in capsys.readouterr().err
    assert not list((tmp_path / "figs").glob("placement_comparison.*"))
