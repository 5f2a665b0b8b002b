"""The peer library mink (kevinzakka/mink, on MuJoCo) doing the constrained IK step's safety job on Task 1.

The robosculpt issue asks the constrained step with its collision dampers (rows axis, clearance
inequality, K = 20) to be at least 5x faster than mink's collision-avoiding step, measured in the same
run: scripts/bench_ik.py imports :func:`mink_collision_step` from here and prints the ratio.

mink's step here: a FrameTask on the tool (position cost 1, orientation cost [1, 1, 0] in the tool's
own frame: the tool axis held, its spin free), ConfigurationLimit (the URDF's joint limits),
VelocityLimit (the URDF's velocity limits) and CollisionAvoidanceLimit between the arm's geoms and the
head, one ``solve_ik`` with daqp at the task's rate, then ``integrate_inplace``. Each step is timed from
setting the target to the end of the integration; the arm-head distance is read every 10 steps, untimed.

The MuJoCo model is the URDF loaded by MuJoCo (its collision cylinders; static links fused), plus a site
``tool`` on the body carrying Pinocchio's ``tool`` frame (at that frame's placement) and the head
ellipsoid of robosculpt.task.PatientModel as a geom of its own mocap body (static: never moved). The head
is a mocap body, not a geom of the world body, because mink drops pairs whose bodies are welded together
or parent and child: on the world body, link 1 (a child of the world) would not be paired with it.
The fixed base segment is fused into the world, so mink pairs 11 geoms with the head (robosculpt pairs 12,
the 12th being that static segment, whose distance never changes); the distance reported is over all 12.
mink 1.3's collision row bounds the step's displacement Delta q by gain (d - d_min) / dt, a velocity, unlike its
other limits (in Delta q): at 800 Hz it hardly bites until d reaches d_min, where its bound drops to 0, so the
arm can end a step a little inside the margin (Task 1: link 6's housing, 0.27 mm in).

Usage: pip install -e '.[bench]'; python scripts/_bench_peers.py
"""

from __future__ import annotations

import os
import time
from importlib.metadata import version

import numpy as np

#: Distance (m) under which a pair enters mink's QP as a row (mink's default is 0.01 m); the minimum distance
#: kept is the patient's margin, 0.005 m for Task 1 (mink's default too).
DETECTION_DISTANCE = 0.02


def mujoco_model(robot, task):
    """The robot's URDF in MuJoCo with a ``tool`` site and the head ellipsoid; also the arm geoms' names."""
    import mujoco

    from robosculpt.task import PatientModel

    spec = mujoco.MjSpec.from_file(str(robot.source))
    spec.compiler.discardvisual = True  # the collision cylinders only (MuJoCo's default for a URDF)
    frame = robot.model.frames[robot.tool_id]
    body = spec.joint(robot.model.names[frame.parentJoint]).parent  # the body the tool frame is fixed to
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(frame.placement.rotation).ravel())
    body.add_site(name="tool", pos=frame.placement.translation, quat=quat)
    tool_body = body.name
    head = next(o for o in PatientModel.for_cone(task.cone, task.spec.patient).obstacles() if o.group == "arm_head")
    if head.shape != "ellipsoid":
        raise ValueError(f"only an ellipsoid head is modelled here, not {head.shape!r}")
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(head.pose[:3, :3]).ravel())
    holder = spec.worldbody.add_body(name="head", mocap=True, pos=head.pose[:3, 3], quat=quat)
    holder.add_geom(name="head", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=head.size)
    model = spec.compile()
    tool_weld = model.body_weldid[model.body(tool_body).id]
    arm = [
        model.geom(i).name
        for i in range(model.ngeom)
        if model.geom(i).name != "head" and model.body_weldid[model.geom_bodyid[i]] != tool_weld
    ]
    return model, arm


def mink_collision_step(robot, task, steps: int = 3000) -> tuple[float, float, int]:
    """Median time (s) of one mink step with collision avoidance, the smallest arm-head distance (m) seen,
    and the number of collision pairs."""
    times, distance, pairs, _ = _run(robot, task, steps)
    return float(np.median(times)), distance, pairs


def _run(robot, task, steps: int) -> tuple[np.ndarray, float, int, float]:
    """Step times (s), smallest arm-head distance (m), mink's pair count, max tool position error (m)."""
    import mink
    import mujoco

    from robosculpt import ik
    from robosculpt.task import PatientModel

    steps = min(steps, task.n - 1)
    model, arm = mujoco_model(robot, task)
    margin = PatientModel.for_cone(task.cone, task.spec.patient).margin  # 0.005 m, robosculpt's margin
    settings = ik.ConstrainedSettings(rows="axis", clearance="inequality")
    q0 = ik.qp.constrained_initial(robot, task, settings, ik.Gains.uniform(20.0))
    qpos = model.qpos0.copy()
    for name, value in zip(robot.joint_names, q0, strict=True):
        qpos[model.jnt_qposadr[model.joint(name).id]] = value
    configuration = mink.Configuration(model, qpos)
    frame = mink.FrameTask("tool", "site", position_cost=1.0, orientation_cost=[1.0, 1.0, 0.0])
    velocities = {name: float(v) for name, v in zip(robot.joint_names, robot.model.velocityLimit, strict=True)}
    collisions = mink.CollisionAvoidanceLimit(
        model,
        [(arm, ["head"])],
        minimum_distance_from_collisions=margin,
        collision_detection_distance=DETECTION_DISTANCE,
    )
    limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, velocities), collisions]
    head = model.geom("head").id
    arm_ids = [model.geom(n).id for n in arm]
    fromto = np.empty(6)
    data, dt = configuration.data, task.dt

    def nearest() -> float:
        return min(mujoco.mj_geomDistance(model, data, g, head, 1.0, fromto) for g in arm_ids)

    times = np.empty(steps)
    distance, err = nearest(), 0.0
    for k in range(steps):
        t0 = time.perf_counter()
        frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(task.R[k + 1]), task.p[k + 1]))
        v = mink.solve_ik(configuration, [frame], dt, solver="daqp", limits=limits)
        configuration.integrate_inplace(v, dt)
        times[k] = time.perf_counter() - t0
        err = max(err, float(np.linalg.norm(data.site("tool").xpos - task.p[k + 1])))
        if k % 10 == 9:
            distance = min(distance, nearest())
    return times, distance, len(collisions.geom_id_pairs), err


def main() -> None:
    import mink  # noqa: F401  (fail early when the bench extra is missing)
    import mujoco

    from robosculpt.model import Robot
    from robosculpt.task import load_spec

    robot = Robot.default()
    task = load_spec("task1").sample()
    load = os.getloadavg()
    times, distance, pairs, err = _run(robot, task, 3000)
    print(f"mink {version('mink')}, mujoco {mujoco.__version__}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(
        f"Task 1, first {times.size} steps at {1 / task.dt:g} Hz, mink FrameTask (axis, spin free) + limits + collisions (daqp)"
    )
    print(f"  median step {np.median(times) * 1e6:8.2f} us   (mean {times.mean() * 1e6:.2f} us)")
    print(f"  min arm-head distance {distance * 1e3:.2f} mm over {pairs} mink pairs (not the tool's body: it enters the cavity)")
    print(f"  max tool position error {err:.2e} m")


if __name__ == "__main__":
    main()
