"""``robosculpt export --format ros2``: the bag read back by rosbags' own Reader and CDR deserializer (Jazzy's
message definitions): one JointTrajectory whose points are the run's q and qdot bit for bit (float64 carried as is)
and whose times are t to the nanosecond (Duration's resolution); the tool's poses against Pinocchio's FK of q on
the committed URDF (the quaternion turned into a matrix by the closed form); MCAP storage; the provenance."""

import json

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from robosculpt.cli import main

TRAJECTORY, POSE, PROVENANCE = "/robosculpt/joint_trajectory", "/robosculpt/tool_pose", "/robosculpt/provenance"


@pytest.fixture(scope="module")
def bag(mastoid_run_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("bag") / "mastoid_bag"
    assert main(["export", str(mastoid_run_file), "--format", "ros2", "-o", str(out)]) == 0
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        messages = {topic: [] for topic in types}
        for connection, timestamp, raw in reader.messages():
            messages[connection.topic].append((timestamp, store.deserialize_cdr(raw, connection.msgtype)))
    return out, types, messages


def quaternion_matrix(x, y, z, w):
    """The rotation of a unit quaternion (closed form)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_the_bag_is_mcap_with_the_three_topics(bag):
    out, types, messages = bag
    meta = YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 8
    assert [p for p in out.iterdir() if p.suffix == ".mcap"]
    assert types == {
        TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
        POSE: "geometry_msgs/msg/PoseStamped",
        PROVENANCE: "std_msgs/msg/String",
    }
    assert len(messages[TRAJECTORY]) == 1 and len(messages[PROVENANCE]) == 1


def test_the_trajectory_reads_back_to_q_and_qdot_bit_for_bit(bag, mastoid_run_file, urdf):
    _, _, messages = bag
    run = np.load(mastoid_run_file)
    ((_, msg),) = messages[TRAJECTORY]
    assert list(msg.joint_names) == urdf.joints and msg.header.frame_id == urdf.base
    positions = np.array([p.positions for p in msg.points])
    velocities = np.array([p.velocities for p in msg.points])
    assert np.array_equal(positions.view(np.uint64), run["q"].view(np.uint64))
    assert np.array_equal(velocities.view(np.uint64), run["qdot"].view(np.uint64))
    ns = np.array([p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in msg.points], dtype=np.int64)
    assert np.all(np.abs(ns - (run["t"] - run["t"][0]) * 1e9) <= 0.5 + 1e-6 * ns)  # the nearest nanosecond
    assert all(p.accelerations.size == 0 and p.effort.size == 0 for p in msg.points)


def test_the_tool_poses_are_pinocchios_fk_of_q(bag, mastoid_run_file, urdf):
    _, _, messages = bag
    run = np.load(mastoid_run_file)
    poses = messages[POSE]
    assert len(poses) == len(run["t"])
    rng = np.random.default_rng(24)
    for k in sorted({0, len(poses) - 1, *rng.integers(0, len(poses), 200).tolist()}):
        timestamp, msg = poses[k]
        (M,) = urdf.fk(run["q"][k])
        o = msg.pose.orientation
        assert msg.header.frame_id == urdf.base
        assert abs(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - run["t"][k]) < 1e-9
        assert abs(timestamp * 1e-9 - run["t"][k]) < 1e-9
        p = msg.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], M[:3, 3], rtol=0, atol=1e-13)
        assert abs(np.linalg.norm([o.x, o.y, o.z, o.w]) - 1) < 1e-12
        np.testing.assert_allclose(quaternion_matrix(o.x, o.y, o.z, o.w), M[:3, :3], rtol=0, atol=1e-12)


def test_the_provenance_is_a_topic_and_the_bags_custom_data(bag, mastoid_run_file):
    out, _, messages = bag
    ((_, msg),) = messages[PROVENANCE]
    prov = json.loads(msg.data)
    meta = YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert json.loads(meta["custom_data"]["robosculpt.provenance"]) == prov
    assert prov["format"] == "ros2" and prov["run"]["samples"] == len(np.load(mastoid_run_file)["t"])
