"""Trajectories out (issue 24): a run as CSV, as a ROS 2 bag, and as 3D Slicer markups and models.

* :mod:`.run`: :class:`ExportRun`, the run's t, q, qdot checked once, the robot's joints, the tool poses (FK);
* :mod:`.provenance`: what every export records (robot, settings, versions, images when recorded);
* :mod:`.csv_table`: ``t, q1..qN, qdot1..qdotN`` with a comment header, floats that read back exactly;
* :mod:`.ros2_bag`: a JointTrajectory and the tool's PoseStamped in an MCAP bag (rosbags, no ROS install);
* :mod:`.image_frame`: the image (LPS, mm) at the robot, from the run or its task file, and its inverse;
* :mod:`.slicer`: the burr's path as a Markups curve and the surfaces as PLY models, in image coordinates;
* :mod:`.output`: no overwrite without ``force``, never half-written (staged beside the target, then renamed).

Export sits beside analysis: it reads results and the model (FK), never view or the front-ends.
"""

from __future__ import annotations

from .csv_table import csv_text, write_csv
from .image_frame import ImageFrame
from .output import check_target, staged_output
from .provenance import provenance
from .ros2_bag import POSE_TOPIC, PROVENANCE_TOPIC, TRAJECTORY_TOPIC, write_bag
from .run import ExportRun, file_sha256
from .slicer import check_cut, write_slicer

__all__ = [
    "ExportRun",
    "ImageFrame",
    "provenance",
    "csv_text",
    "write_csv",
    "write_bag",
    "write_slicer",
    "check_cut",
    "check_target",
    "staged_output",
    "file_sha256",
    "FORMATS",
    "TRAJECTORY_TOPIC",
    "POSE_TOPIC",
    "PROVENANCE_TOPIC",
]

#: The formats of ``robosculpt export --format``.
FORMATS = ("csv", "ros2", "slicer")
