"""The mesh head (issue 24, item 3): distance error and cost of coal's BVH against the signed-distance field, and the
constrained IK step with the triangulated head against the ellipsoid.

1. Heads: the default ellipsoid (0.08, 0.10, 0.12 m) triangulated (icosphere, 20480 triangles) and the same with an
   ear and a dent (manifold3d booleans, tests/oracles/heads.py). The field's build time.
2. Error against brute-force exact point-triangle distances (every triangle), at points within 30 mm of the bumped
   head: (a) coal BVHModelOBBRSS distance from a point (a 1e-9 m sphere), unsigned: inside reads positive; (b) the
   field (trilinear, pitch 2 mm).
3. Cost of one link cylinder's (r 10 mm, 70 mm) distance: coal's ellipsoid, coal's BVH of the mesh, the field.
4. Task 1, constrained (rows axis, clearance inequality, K = 20) at ``--rate`` Hz (default 100): median step with the
   ellipsoid and with the triangulated head, and their ratio (the issue asks for at most 2).

Usage: python scripts/bench_head.py [--rate 100]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.oracles.heads import SEMI_AXES, bumped_head, ellipsoid_mesh, opening_frame_ellipsoid, signed_distance, write_head_task


def _median_us(fn, n: int = 2000) -> float:
    times = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        fn(k)
        times[k] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def _bvh(mesh):
    import coal

    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(mesh.faces), len(mesh.vertices))
    bvh.addVertices(np.asarray(mesh.vertices, dtype=float))
    bvh.addTriangles(np.asarray(mesh.faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def heads_and_errors() -> None:
    import coal

    from robosculpt.model.field_distance import SHAPE_KINDS, shape_distances
    from robosculpt.task.head import FIELD_ERROR, HeadMesh, head_field

    ell, bumped = ellipsoid_mesh(5), bumped_head()
    for name, mesh in (("ellipsoid", ell), ("bumped", bumped)):
        t0 = time.perf_counter()
        field = head_field(HeadMesh.from_trimesh(mesh))
        print(
            f"{name}: {len(mesh.faces)} triangles, field {field.values.shape} at {field.pitch * 1e3:g} mm, "
            f"built in {time.perf_counter() - t0:.2f} s (first call includes numba's compile or cache load)"
        )
    rng = np.random.default_rng(0)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = np.vstack([d * SEMI_AXES * rng.uniform(0.85, 1.25, (200, 1)), [0.085, 0, 0] + rng.normal(scale=0.02, size=(60, 3))])
    exact = signed_distance(bumped, pts)
    keep = np.abs(exact) < 0.03
    pts, exact = pts[keep], exact[keep]
    field = head_field(HeadMesh.from_trimesh(bumped))
    err_f = field(pts) - exact
    bvh = _bvh(bumped)
    point = coal.Sphere(1e-9)
    coal_d = []
    for p in pts:
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        coal_d.append(coal.distance(bvh, coal.Transform3s(), point, coal.Transform3s(np.eye(3), p), req, res))
    err_b = np.array(coal_d) - exact
    inside = exact < 0
    print(f"\nerror against brute force, {len(pts)} points within 30 mm of the bumped head ({inside.sum()} inside):")
    print(
        f"  (a) coal BVH (unsigned)   outside: max |err| {np.abs(err_b[~inside]).max() * 1e3:.4f} mm; "
        f"inside: {int((np.array(coal_d)[inside] > 0).sum())} of {inside.sum()} read positive (no sign)"
    )
    out = ~inside
    print(
        f"  (b) field, pitch 2 mm     outside: max err {err_f[out].max() * 1e3:+.4f} mm (farther), min "
        f"{err_f[out].min() * 1e3:+.4f} mm (nearer); inside: {err_f[inside].min() * 1e3:+.4f} .. "
        f"{err_f[inside].max() * 1e3:+.4f} mm, all signs right: {bool(np.all((field(pts) < 0) == inside))}; "
        f"p95 |err| {np.percentile(np.abs(err_f), 95) * 1e3:.4f} mm; stated bound {FIELD_ERROR * 1e3:.2f} mm "
        "(outside, on the farther side; both sides off creases)"
    )

    # one link cylinder about the head: the three ways
    from scipy.spatial.transform import Rotation

    R = Rotation.random(200, random_state=1).as_matrix()
    c = d * SEMI_AXES * rng.uniform(1.1, 1.4, (200, 1))
    cyl, ellipsoid = coal.Cylinder(0.01, 0.07), coal.Ellipsoid(*SEMI_AXES)
    bvh_e = _bvh(ell)
    field_e = head_field(HeadMesh.from_trimesh(ell))

    def with_coal(obj):
        def one(k):
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            coal.distance(obj, coal.Transform3s(), cyl, coal.Transform3s(R[k % 200], c[k % 200]), req, res)

        return one

    kind, size = np.array([SHAPE_KINDS["cylinder"]]), np.array([[0.01, 0.035, 0.0]])

    def with_field(k):
        shape_distances(field_e, kind, size, R[k % 200][None], c[k % 200][None])

    with_field(0)
    print("\none link cylinder's distance to the head (median over 2000 poses 10-40 % beyond the ellipsoid):")
    print(f"  coal Ellipsoid (today)           {_median_us(with_coal(ellipsoid)):8.1f} us")
    print(f"  (a) coal BVH of the mesh          {_median_us(with_coal(bvh_e), 400):8.1f} us")
    print(f"  (b) the field (numba)             {_median_us(with_field):8.1f} us")


def ik_steps(rate: float) -> None:
    from robosculpt import ik
    from robosculpt.model import Robot
    from robosculpt.task import load_spec

    robot = Robot.default()
    gains, safe = ik.Gains.uniform(20.0), ik.ConstrainedSettings(rows="axis", clearance="inequality")
    with tempfile.TemporaryDirectory() as folder:
        task = write_head_task(Path(folder), opening_frame_ellipsoid(5))
        runs = {}
        for name, source in (("ellipsoid", "task1"), ("mesh head", task)):
            spec = load_spec(source).with_rate(rate)
            runs[name] = ik.run_spec(robot, spec, formulation="constrained", constrained=safe, gains=gains).result
    e, m = runs["ellipsoid"], runs["mesh head"]
    print(f"\nTask 1 constrained at {rate:g} Hz ({e.n} steps):")
    for name, run in runs.items():
        print(
            f"  {name:10s} median step {run.step_time * 1e6:9.1f} us, min arm-head (dampers) "
            f"{np.min(run.extras['min_distance_arm_head']) * 1e3:.3f} mm, failure {run.failure}"
        )
    n = min(e.n, m.n)
    dq = np.abs(m.q[:n] - e.q[:n]).max()
    print(f"  ratio mesh / ellipsoid {m.step_time / e.step_time:.2f}; max |q_mesh - q_ellipsoid| {dq:.2e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--no-ik", action="store_true", help="skip part 4")
    args = parser.parse_args()
    heads_and_errors()
    if not args.no_ik:
        ik_steps(args.rate)


if __name__ == "__main__":
    main()
