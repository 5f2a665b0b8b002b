"""The run an export writes out: its joint trajectory checked once, the robot's joints, and the tool poses by FK.

Every format reads the same :class:`ExportRun`: ``t`` (s), ``q`` and ``qdot`` of the run file exactly as stored
(float64, never recomputed, so that a file read back gives the run's values bit for bit), the joint names and
types of the robot that judges the file (``robosculpt.cli._common.robot_for_result``: the user's robot, compared
with the run's record), and the tool frame's poses, the forward kinematics of ``q(t)`` through that robot.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..errors import InvalidInput

if TYPE_CHECKING:
    from ..model.robot import Robot

__all__ = ["ExportRun", "file_sha256"]


def file_sha256(path: str | os.PathLike[str]) -> str:
    """sha256 (hex) of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _finite(name: str, a: np.ndarray, t: np.ndarray, source: str) -> None:
    """Refuse a NaN or an infinity, naming the array, the sample and its time."""
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argwhere(bad.reshape(len(a), -1).any(axis=1))[0, 0])
        when = float(t[k]) if np.isfinite(t[k]) else None
        raise InvalidInput(
            "the run holds a non-finite value: nothing is exported",
            field=f"{source}: {name}",
            value=str(a[k].tolist()) if a.ndim > 1 else float(a[k]),
            expected="finite numbers",
            time=when,
            index=k,
        )


@dataclass(frozen=True, eq=False)
class ExportRun:
    """A run file's trajectory as the exports write it.

    Attributes:
        data: The run file's arrays (:func:`robosculpt.io.load_npz`).
        robot: The robot that judges it (its joints and its tool frame).
        source: The run file's path, for messages and the provenance.
        t: Time of each kept step (s), (n,).
        q: Joint positions (rad or m), (n, N).
        qdot: Joint rates (rad/s or m/s), (n, N).
    """

    data: Mapping[str, Any]
    robot: Robot
    source: str
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray

    @classmethod
    def of(cls, data: Mapping[str, Any], robot: Robot, source: str) -> ExportRun:
        """Check that ``data`` is a whole run of ``robot`` with finite ``t``, ``q``, ``qdot``.

        Raises:
            InvalidInput: not a run file (its kind named), a run that stopped early (its time and reason), an array
                missing or of the wrong shape, a NaN or infinity (the array, the sample and its time), times not
                increasing.
        """
        kind = schema.validate(data, source)
        if kind is not schema.RUN:
            raise InvalidInput(
                f"not a run file (a {kind.name} file)", field=f"{source}: {schema.KIND}", value=kind.name, expected="run"
            )
        if schema.FAILURE_MESSAGE in data:
            when = float(data[schema.FAILURE_TIME]) if schema.FAILURE_TIME in data else None
            raise InvalidInput(
                f"the run stopped early ({data[schema.FAILURE_MESSAGE]}): its trajectory is not the whole plan, and "
                "is not exported",
                field=f"{source}: {schema.FAILURE_MESSAGE}",
                expected="a run that reached the task's end",
                time=when,
            )
        t = np.asarray(data[schema.T], dtype=np.float64)
        q = np.asarray(data[schema.Q], dtype=np.float64)
        qdot = np.asarray(data[schema.QDOT], dtype=np.float64)
        n = robot.nq
        for name, a, shape in ((schema.Q, q, (len(t), n)), (schema.QDOT, qdot, (len(t), n))):
            if a.shape != shape:
                raise InvalidInput(
                    "the run's array has the wrong shape", field=f"{source}: {name}", value=a.shape, expected=str(shape)
                )
        if len(t) < 1:
            raise InvalidInput("the run has no samples", field=f"{source}: {schema.T}", value=0, expected="at least 1")
        for name, a in ((schema.T, t), (schema.Q, q), (schema.QDOT, qdot)):
            _finite(name, a, t, source)
        steps = np.diff(t)
        if (steps <= 0).any():
            k = int(np.argmax(steps <= 0)) + 1
            raise InvalidInput(
                "the run's times do not increase",
                field=f"{source}: {schema.T}",
                value=float(t[k]),
                expected="increasing",
                index=k,
            )
        return cls(data, robot, source, t, q, qdot)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The robot's joint names, in q's order (the URDF's movable joints)."""
        return self.robot.joint_names

    @property
    def prismatic(self) -> np.ndarray:
        """(N,) bool: the joint is prismatic (m, m/s), else revolute (rad, rad/s)."""
        return np.asarray(self.robot.is_prismatic, dtype=bool)

    def units(self) -> tuple[tuple[str, str], ...]:
        """(position unit, rate unit) of each joint: ("m", "m/s") or ("rad", "rad/s")."""
        return tuple(("m", "m/s") if p else ("rad", "rad/s") for p in self.prismatic)

    @property
    def base_link(self) -> str:
        """The robot's root link (the first body frame on the universe joint): the frame of the poses."""
        import pinocchio as pin

        model = self.robot.model
        for frame in model.frames:
            if frame.type == pin.FrameType.BODY and frame.parentJoint == 0:
                return str(frame.name)
        return "universe"

    @cached_property
    def tool_poses(self) -> np.ndarray:
        """(n, 4, 4) the tool frame's pose in the base frame at every sample (m), FK of q(t) (Pinocchio).

        Pinocchio is called directly, not through :meth:`Robot.fk`, whose per-call check of q cost 80 % of the time:
        q was checked once, whole, by :meth:`of` (shape, finite)."""
        import pinocchio as pin

        model, data, frame = self.robot.model, self.robot.model.createData(), self.robot.tool_id
        out = np.empty((len(self.q), 4, 4))
        for k, row in enumerate(self.q):
            pin.forwardKinematics(model, data, row)
            out[k] = pin.updateFramePlacement(model, data, frame).homogeneous
        return out

    @property
    def burr_path(self) -> np.ndarray:
        """(n, 3) the tool frame's origin (the burr's centre) in the base frame (m)."""
        return np.ascontiguousarray(self.tool_poses[:, :3, 3])
