"""The constrained IK with a mesh head (issue 24, item 3): the default head triangulated keeps the margin as the
ellipsoid does, and the run records the head it was kept off."""

import numpy as np
import pytest

from robosculpt import ik, schema
from robosculpt.model import CollisionScene
from robosculpt.task import PatientModel, load_spec
from robosculpt.task.head import FIELD_ERROR
from tests.oracles.distances import arm_head_oracle
from tests.oracles.heads import chord_bound, opening_frame_ellipsoid, write_head_task

GAINS = ik.Gains.uniform(20.0)
SAFE = ik.ConstrainedSettings(rows="axis", clearance="inequality")


@pytest.mark.slow
def test_task1_with_the_triangulated_head_keeps_the_margin_and_matches_the_ellipsoid_run(tmp_path, robot):
    mesh = opening_frame_ellipsoid(5)
    spec = load_spec(write_head_task(tmp_path, mesh)).with_rate(100.0)
    run = ik.run_spec(robot, spec, formulation="constrained", constrained=SAFE, gains=GAINS).result
    base = ik.run_spec(robot, load_spec("task1").with_rate(100.0), formulation="constrained", constrained=SAFE, gains=GAINS)
    assert run.failure is None and base.result.failure is None
    # the margin, judged by coal on the URDF's own geometry against the ellipsoid the mesh triangulates (an oracle
    # independent of the field): the mesh lies inside the ellipsoid by at most the chord, the field errs by FIELD_ERROR
    ell = PatientModel.for_cone(spec.cone, {})
    oracle = arm_head_oracle(robot.urdf_text, run.q[::2], ell.centre, ell.rotation, ell.semi_axes)
    assert oracle >= 0.005 - FIELD_ERROR - chord_bound(mesh), f"{oracle * 1e3:.3f} mm"
    # and by the run's own head (the field): the dampers' margin
    a = run.arrays()
    recorded = PatientModel.from_arrays(a)
    assert recorded is not None and recorded.head is not None and len(a[schema.PATIENT_HEAD_FACES]) == len(mesh.faces)
    scene = CollisionScene(robot, recorded)
    own = min(scene.distances(q)[scene.groups["arm_head"]].min() for q in run.q[::2])
    assert own >= 0.005 - 1e-6
    # the same motion as the ellipsoid's run: the tool tracks the same path, the arm keeps within 5 mrad of it
    n = min(run.n, base.result.n)
    assert abs(run.n - base.result.n) <= 2
    assert np.abs(run.q[:n] - base.result.q[:n]).max() <= 5e-3
    assert run.max_errors()[0] <= 1e-5
