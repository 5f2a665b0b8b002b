"""``robosculpt ik TASK --check-collisions -o RUN.npz``: the printed block and the distance arrays.

Oracle: the distances recomputed with coal directly, not through the package:

* the head is a ``coal.Ellipsoid`` placed as robosculpt.analysis.PatientModel.for_cone documents it:
  centre = o_b - c z_s with o_b = o_s + hbar_s z_s (CONVENTIONS.md) and c the semi-axis along z_s,
  axes along the section frame; the table (``[patient] table = true``) a ``coal.Box`` centred under
  the head, its top at the lower of the head's lowest point (the ellipsoid's support along -z)
  and the robot's base plane z = 0;
* the links' collision geometry from ``pinocchio.buildGeomFromUrdf`` placed by
  ``pinocchio.updateGeometryPlacements`` at the run's q;
* the pair groups as the collisions module documents them: arm_head = every link but the tool
  (link7) against the head, arm_table = every moving link (not the fixed base) against the
  table, self = links i, j with
  |i - j| >= 2 less the pairs already touching at q_mid with the tool retracted or extended;
* ``coal.distance`` per pair, each pair warm-started from its own previous GJK result along the
  checked samples (coal's cached guess, as Pinocchio's per-pair GeometryData does): with the same
  GJK tolerance (coal's default 1e-6) this reproduces the file to ~1e-12. Against distances
  converged to 1e-12 the file agrees to the 1e-6 m GJK tolerance, which is what the run stores.
"""

import re

import coal
import numpy as np
import pinocchio as pin
import pytest

from robosculpt._resources import default_urdf_path, preset_path
from robosculpt.cli import main
from robosculpt.model import Q_MID

MARGIN = 0.005
SEMI_AXES = np.array([0.08, 0.10, 0.12])
TABLE_SIZE = np.array([0.6, 0.5, 0.05])
#: World height of the robot's base plane (base_link stands on it); the table top is never above it.
BASE_PLANE_Z = 0.0
STRIDE = 8


def short_task(folder, table=False):
    """Task 1 over 4 s (the preset's text with its duration replaced), optionally with the table."""
    text = preset_path("task1").read_text()
    assert "duration = 60.0" in text
    text = text.replace("duration = 60.0", "duration = 4.0")
    if table:
        text += "\n[patient]\ntable = true\n"
    path = folder / ("short_table.toml" if table else "short.toml")
    path.write_text(text)
    return path


def link_index(name):
    """``link3_0`` -> 3, ``base_link_0`` -> 0 (the collision geometries' names)."""
    if name.startswith("base_link"):
        return 0
    m = re.fullmatch(r"link(\d+)_\d+", name)
    return int(m.group(1)) if m else -1


class CoalOracle:
    """Distances of the three pair groups by coal.distance, one warm-started GJK per pair."""

    def __init__(self, robot, cone_origin, cone_rotation, section_depth, table):
        self.robot = robot
        self.gm = pin.buildGeomFromUrdf(robot.model, str(default_urdf_path()), pin.GeometryType.COLLISION)
        self.gd = pin.GeometryData(self.gm)
        self.names = [g.name for g in self.gm.geometryObjects]
        z = cone_rotation[:, 2]
        centre = cone_origin + section_depth * z - SEMI_AXES[2] * z
        self.head_centre = centre
        self.shapes = {"head": (coal.Ellipsoid(*SEMI_AXES), coal.Transform3s(cone_rotation, centre))}
        if table:
            low = centre[2] - np.linalg.norm((cone_rotation @ np.diag(SEMI_AXES))[2])  # support along -z
            top = min(low, BASE_PLANE_Z)  # the table never cuts through the robot's base
            table_centre = np.array([centre[0], centre[1], top - 0.5 * TABLE_SIZE[2]])
            self.shapes["table"] = (coal.Box(*TABLE_SIZE), coal.Transform3s(np.eye(3), table_centre))
        n = len(self.names)
        idx = [link_index(s) for s in self.names]
        tool = robot.nq
        self.groups = {
            "arm_head": [(i, "head") for i in range(n) if idx[i] != tool],
            "arm_table": [(i, "table") for i in range(n) if self.gm.geometryObjects[i].parentJoint != 0] if table else [],
            "self": [(a, b) for a in range(n) for b in range(a + 1, n) if min(idx[a], idx[b]) >= 0 and abs(idx[a] - idx[b]) >= 2],
        }
        touching = set()
        for q7 in (robot.limits.lower[6], robot.limits.upper[6]):
            q = Q_MID.copy()
            q[6] = q7
            d = self._distances(q, self.groups["self"], warm=False)
            touching |= {p for p, v in zip(self.groups["self"], d, strict=True) if v < 1e-6}
        self.groups["self"] = [p for p in self.groups["self"] if p not in touching]
        self._cache = {}

    def _shape(self, key):
        if isinstance(key, str):
            return self.shapes[key]
        M = self.gd.oMg[key]
        return self.gm.geometryObjects[key].geometry, coal.Transform3s(M.rotation, M.translation)

    def _distances(self, q, pairs, warm=True, tolerance=None):
        pin.forwardKinematics(self.robot.model, self.robot.data, q)
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, self.gm, self.gd)
        out = []
        for pair in pairs:
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            if tolerance is not None:
                req.gjk_tolerance = tolerance
            if warm:
                req.gjk_initial_guess = coal.GJKInitialGuess.CachedGuess
                if pair in self._cache:
                    req.cached_gjk_guess, req.cached_support_func_guess = self._cache[pair]
            out.append(coal.distance(*self._shape(pair[0]), *self._shape(pair[1]), req, res))
            if warm:
                self._cache[pair] = (res.cached_gjk_guess.copy(), res.cached_support_func_guess.copy())
        return np.array(out)

    def along(self, qs):
        """Per group: min distance at each q (in order, warm-started) and the closest pair's names per q."""
        mins = {g: np.full(len(qs), np.inf) for g in self.groups}
        pairs = {g: [None] * len(qs) for g in self.groups}
        for row, q in enumerate(qs):
            for g, ps in self.groups.items():
                if ps:
                    d = self._distances(q, ps)
                    j = int(np.argmin(d))
                    mins[g][row] = d[j]
                    pairs[g][row] = tuple(p if isinstance(p, str) else self.names[p] for p in ps[j])
        return mins, pairs

    def converged(self, q, group):
        """Min distance of a group at q with GJK converged to 1e-12 (no warm start)."""
        return float(self._distances(q, self.groups[group], warm=False, tolerance=1e-12).min())


@pytest.fixture(scope="module", params=[False, True], ids=["no_table", "table"])
def run(request, tmp_path_factory, robot):
    """Run the CLI in a fresh folder; return (status, stdout, arrays, oracle results)."""
    import contextlib
    import io
    import os

    folder = tmp_path_factory.mktemp("ik_collisions")
    task = short_task(folder, table=request.param)
    out = io.StringIO()
    cwd = os.getcwd()
    os.chdir(folder)  # relative output path, as a user would type it
    try:
        with contextlib.redirect_stdout(out):
            status = main(["ik", str(task), "--check-collisions", "-o", "run.npz", "--quiet"])
    finally:
        os.chdir(cwd)
    with np.load(folder / "run.npz") as z:
        data = {k: z[k] for k in z.files}
    oracle = CoalOracle(robot, data["cone_origin"], data["cone_rotation"], data["cone_dims"][2], table=request.param)
    rows = np.unique(np.r_[np.arange(0, data["t"].size, STRIDE), data["t"].size - 1])
    mins, pairs = oracle.along(data["q"][rows])
    return {
        "status": status,
        "stdout": out.getvalue(),
        "data": data,
        "oracle": oracle,
        "rows": rows,
        "mins": mins,
        "pairs": pairs,
        "table": request.param,
    }


def test_head_placement_is_the_documented_one(run, task1_spec):
    """The oracle's head: on the opening, normal z_s there (the PatientModel docstring), from the file's cone."""
    from robosculpt.analysis import PatientModel

    d = run["data"]
    pm = PatientModel.for_cone(task1_spec.cone)
    np.testing.assert_allclose(run["oracle"].head_centre, pm.centre, rtol=0, atol=1e-15)
    # the opening centre o_b lies on the ellipsoid: ((o_b - c) in the section frame / axes) has unit norm
    R = d["cone_rotation"]
    o_b = d["cone_origin"] + d["cone_dims"][2] * R[:, 2]
    assert np.linalg.norm((R.T @ (o_b - run["oracle"].head_centre)) / SEMI_AXES) == pytest.approx(1.0, abs=1e-14)


def test_collision_arrays(run):
    d, rows = run["data"], run["rows"]
    np.testing.assert_array_equal(d["collision_t"], d["t"][rows])  # every 8th sample and the last
    assert d["collision_t"][-1] == d["t"][-1] == 4.0
    assert float(d["collision_margin"]) == MARGIN
    for g in ("arm_head", "arm_table", "self"):
        assert d[f"min_distance_{g}"].shape == rows.shape
    if not run["table"]:
        assert np.all(d["min_distance_arm_table"] == np.inf)  # no table: an empty group


@pytest.mark.parametrize("group", ["arm_head", "arm_table", "self"])
def test_distances_match_coal(run, group):
    d = run["data"]
    want = run["mins"][group]
    got = d[f"min_distance_{group}"]
    if not np.isfinite(want).any():
        assert not np.isfinite(got).any()
        return
    # the same GJK (tolerance, warm start) as the run: the same numbers
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # against distances converged to 1e-12, at a few samples: within coal's default GJK tolerance (1e-6 m)
    for row in np.linspace(0, len(run["rows"]) - 1, 6).astype(int):
        q = d["q"][run["rows"][row]]
        assert got[row] == pytest.approx(run["oracle"].converged(q, group), abs=2e-6)


def expected_line(run, group):
    """The block's line for a group, from the oracle's numbers (GroupSummary.describe('m'))."""
    mins, t = run["mins"][group], run["data"]["collision_t"]
    k = int(np.argmin(mins))
    a, b = run["pairs"][group][k]
    bad = np.flatnonzero(mins < MARGIN)
    state = "ok" if bad.size == 0 else f"VIOLATED, first at t = {t[bad[0]]:.6g} s"
    return f"  {group:10s} min {mins[k]: .4g} m at t = {t[k]:.4g} s ({a} - {b}); {state}"


def test_printed_collision_block(run):
    violated = any(m.min() < MARGIN for m in run["mins"].values())
    assert run["status"] == (4 if violated else 0)  # exit 4: a safety margin violated (the README's table)
    lines = run["stdout"].splitlines()
    (head,) = [i for i, line in enumerate(lines) if line.startswith("collisions (")]
    assert re.fullmatch(r"collisions \(every 8 samples, margin 0\.005 m, [\d.]+ us per configuration\):", lines[head])
    groups = ["arm_head", "arm_table", "self"] if run["table"] else ["arm_head", "self"]
    assert lines[head + 1 : head + 1 + len(groups)] == [expected_line(run, g) for g in groups]
    assert lines[head + 1 + len(groups)] == "wrote run.npz"
    # Task 1 brings link 5 into the head's margin (the thesis's geometry, 4 s or 60 s alike)
    assert "VIOLATED" in expected_line(run, "arm_head") and run["mins"]["arm_head"].min() < 0
