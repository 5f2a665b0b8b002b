"""A robot's kinematic tree as plain arrays, for the batched kernels of the workspace maps (chapter 6).

:class:`KinematicChain` reads Pinocchio's model once: each joint's parent, placement at zero,
kind (revolute or prismatic) and unit axis, and the tool frame's placement on its joint. From
these arrays :meth:`KinematicChain.kinematics` computes the tool pose and the geometric Jacobian
(D.6) of a million configurations in a numba kernel that releases the GIL, at a fraction of a
Pinocchio call from Python each. Pinocchio stays the reference: the tests compare both to 1e-14.

The arrays are small and picklable, so a chain travels to worker processes or Dask workers
instead of a URDF to rebuild there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validate import array_of_shape

if TYPE_CHECKING:
    from .robot import Robot

__all__ = ["KinematicChain", "AXES"]

#: Pinocchio's joint models with a fixed unit axis: (prismatic, axis).
AXES = {
    "JointModelRX": (False, (1.0, 0.0, 0.0)),
    "JointModelRY": (False, (0.0, 1.0, 0.0)),
    "JointModelRZ": (False, (0.0, 0.0, 1.0)),
    "JointModelPX": (True, (1.0, 0.0, 0.0)),
    "JointModelPY": (True, (0.0, 1.0, 0.0)),
    "JointModelPZ": (True, (0.0, 0.0, 1.0)),
}
_UNALIGNED = {"JointModelRevoluteUnaligned": False, "JointModelPrismaticUnaligned": True}


@dataclass(frozen=True)
class KinematicChain:
    """The kinematic tree of a robot with one-degree-of-freedom joints, as arrays.

    Attributes:
        parent: (nj,) index of each joint's parent joint, -1 for the world (tree order).
        q_index: (nj,) each joint's entry of q.
        prismatic: (nj,) True for a prismatic joint, False for a revolute one.
        axis: (nj, 3) each joint's unit axis in its own frame.
        placement_rotation, placement_translation: (nj, 3, 3), (nj, 3) m: each joint's frame
            in its parent's at zero (URDF ``<origin>``, fixed joints folded in).
        tool_joint: the joint that carries the tool frame.
        tool_rotation, tool_translation: (3, 3), (3,) m: the tool frame in that joint's frame.
        moves_tool: (nj,) True for the joints on the tool's branch (the others' columns are 0).
    """

    parent: np.ndarray
    q_index: np.ndarray
    prismatic: np.ndarray
    axis: np.ndarray
    placement_rotation: np.ndarray
    placement_translation: np.ndarray
    tool_joint: int
    tool_rotation: np.ndarray
    tool_translation: np.ndarray
    moves_tool: np.ndarray

    @property
    def nq(self) -> int:
        return int(self.parent.shape[0])

    @classmethod
    def of(cls, robot: Robot) -> KinematicChain | None:
        """The chain of ``robot``'s Pinocchio model and tool frame; None when a joint is of another kind."""
        model = robot.model
        prismatic, axis = [], []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            name = joint.shortname()
            if name in AXES:
                kind, direction = AXES[name]
            elif name in _UNALIGNED:
                kind, direction = _UNALIGNED[name], tuple(np.asarray(joint.extract().axis, dtype=float))
            else:
                return None
            if joint.nq != 1 or joint.idx_q != i - 1 or model.parents[i] >= i:
                return None
            prismatic.append(kind)
            axis.append(direction)
        frame = model.frames[robot.tool_id]
        tool_joint = int(frame.parentJoint)
        if tool_joint == 0:
            return None  # a tool on the world does not move
        moves = np.zeros(model.njoints - 1, dtype=bool)
        moves[[j - 1 for j in model.supports[tool_joint] if j > 0]] = True
        placements = [model.jointPlacements[i] for i in range(1, model.njoints)]
        return cls(
            parent=np.array([model.parents[i] - 1 for i in range(1, model.njoints)], dtype=np.int64),
            q_index=np.arange(model.njoints - 1, dtype=np.int64),
            prismatic=np.array(prismatic, dtype=np.bool_),
            axis=np.array(axis, dtype=float).reshape(-1, 3),
            placement_rotation=np.array([p.rotation for p in placements], dtype=float).reshape(-1, 3, 3),
            placement_translation=np.array([p.translation for p in placements], dtype=float).reshape(-1, 3),
            tool_joint=tool_joint - 1,
            tool_rotation=np.ascontiguousarray(frame.placement.rotation, dtype=float),
            tool_translation=np.array(frame.placement.translation, dtype=float),
            moves_tool=moves,
        )

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool position (n, 3) m, rotation (n, 3, 3) and 6xN Jacobian (n, 6, nq) of each row of q (n, nq).

        Args:
            q: Configurations (n, nq), rad or m (its shape and numbers checked; no other check: a hot path).

        Raises:
            InvalidInput: ``q`` is not a numeric (n, nq) array (the kernel would read past its end).
        """
        from ._kernels import chain_kinematics

        q = array_of_shape(q, "q", (None, self.nq), f"a numeric (n, {self.nq}) array of configurations")
        n = q.shape[0]
        position, rotation, jacobian = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 6, self.nq))
        chain_kinematics(
            q=np.ascontiguousarray(q, dtype=float),
            parent=self.parent,
            q_index=self.q_index,
            prismatic=self.prismatic,
            axis=self.axis,
            placement_rotation=self.placement_rotation,
            placement_translation=self.placement_translation,
            tool_joint=self.tool_joint,
            tool_rotation=self.tool_rotation,
            tool_translation=self.tool_translation,
            moves_tool=self.moves_tool,
            position=position,
            rotation=rotation,
            jacobian=jacobian,
        )
        return position, rotation, jacobian
