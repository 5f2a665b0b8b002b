"""The run as a ROS 2 bag (rosbags; no ROS install): MCAP storage, bag format version 8 (ROS 2 Jazzy).

Topics (message definitions of ROS 2 Jazzy, the current LTS; those three types are the same in Humble):

* ``/robosculpt/joint_trajectory`` (:data:`TRAJECTORY_TOPIC`): one ``trajectory_msgs/msg/JointTrajectory``,
  ``joint_names`` the URDF's movable joints in q's order, one point a sample: ``positions`` = q, ``velocities`` =
  qdot (float64 as stored: they read back bit for bit), ``time_from_start`` = t - t[0] in whole nanoseconds
  (``builtin_interfaces/Duration``'s resolution; t itself is exact in the CSV). Header frame: the base link.
* ``/robosculpt/tool_pose`` (:data:`POSE_TOPIC`): one ``geometry_msgs/msg/PoseStamped`` a sample, the tool frame's
  pose (FK of q(t) through the robot, m and a unit quaternion x, y, z, w) in the robot's base link.
* ``/robosculpt/provenance`` (:data:`PROVENANCE_TOPIC`): one ``std_msgs/msg/String``, the provenance as JSON;
  the same JSON is in the bag's ``metadata.yaml`` as ``custom_data["robosculpt.provenance"]``.

The bag's clock is the run's time, not the wall clock (the header stamps are t, the records' times t - t[0], in
ns): the bag is a plan, not a recording, and the same run gives the same bag.
rosbags 0.11 writes MCAP (``StoragePlugin.MCAP``), so no sqlite3 fallback is needed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np

from .run import ExportRun

__all__ = ["write_bag", "TRAJECTORY_TOPIC", "POSE_TOPIC", "PROVENANCE_TOPIC", "PROVENANCE_KEY", "BAG_VERSION", "nanoseconds"]

TRAJECTORY_TOPIC = "/robosculpt/joint_trajectory"
POSE_TOPIC = "/robosculpt/tool_pose"
PROVENANCE_TOPIC = "/robosculpt/provenance"
#: The key of the provenance in the bag's ``custom_data``.
PROVENANCE_KEY = "robosculpt.provenance"
#: rosbag2's metadata version: 8 is ROS 2 Jazzy's (rosbags writes 8 or 9).
BAG_VERSION: Final[Literal[8]] = 8


def nanoseconds(t: np.ndarray) -> np.ndarray:
    """Times (s) as whole nanoseconds (int64), rounded to the nearest."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def write_bag(run: ExportRun, folder: str | os.PathLike[str], prov: dict[str, Any]) -> Path:
    """Write the bag (module docstring) into the new folder ``folder`` (rosbag2's layout: ``metadata.yaml`` and
    ``<name>_0.mcap``). The caller stages it (:func:`robosculpt.export.output.staged_output`); it must not exist."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from scipy.spatial.transform import Rotation

    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    Time, Duration, Header = T["builtin_interfaces/msg/Time"], T["builtin_interfaces/msg/Duration"], T["std_msgs/msg/Header"]
    Point, Quaternion, Pose = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Pose"]
    PoseStamped, String = T["geometry_msgs/msg/PoseStamped"], T["std_msgs/msg/String"]
    Trajectory, TrajectoryPoint = T["trajectory_msgs/msg/JointTrajectory"], T["trajectory_msgs/msg/JointTrajectoryPoint"]

    base = run.base_link
    stamps = nanoseconds(run.t)
    start = nanoseconds(run.t - run.t[0])

    def stamp(ns: int) -> tuple[int, int]:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        return sec, nsec

    empty = np.zeros(0, dtype=np.float64)
    points = []
    for k in range(len(run.t)):
        sec, nsec = stamp(start[k])
        points.append(
            TrajectoryPoint(
                positions=np.ascontiguousarray(run.q[k], dtype=np.float64),
                velocities=np.ascontiguousarray(run.qdot[k], dtype=np.float64),
                accelerations=empty,
                effort=empty,
                time_from_start=Duration(sec=sec, nanosec=nsec),
            )
        )
    sec0, nsec0 = stamp(stamps[0])
    trajectory = Trajectory(
        header=Header(stamp=Time(sec=sec0, nanosec=nsec0), frame_id=base), joint_names=list(run.joint_names), points=points
    )
    poses = run.tool_poses
    quats = Rotation.from_matrix(poses[:, :3, :3]).as_quat()  # x, y, z, w
    text = json.dumps(prov, sort_keys=True)
    with Writer(Path(folder), version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.set_custom_data(PROVENANCE_KEY, text)
        c_traj = writer.add_connection(TRAJECTORY_TOPIC, Trajectory.__msgtype__, typestore=store)
        c_pose = writer.add_connection(POSE_TOPIC, PoseStamped.__msgtype__, typestore=store)
        c_prov = writer.add_connection(PROVENANCE_TOPIC, String.__msgtype__, typestore=store)
        writer.write(c_prov, int(start[0]), store.serialize_cdr(String(data=text), String.__msgtype__))
        writer.write(c_traj, int(start[0]), store.serialize_cdr(trajectory, Trajectory.__msgtype__))
        for k in range(len(run.t)):
            sec, nsec = stamp(stamps[k])
            x, y, z = (float(v) for v in poses[k, :3, 3])
            qx, qy, qz, qw = (float(v) for v in quats[k])
            msg = PoseStamped(
                header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=base),
                pose=Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
            )
            writer.write(c_pose, int(start[k]), store.serialize_cdr(msg, PoseStamped.__msgtype__))
    return Path(folder)
