"""The robot model: a URDF loaded by Pinocchio (section 3.1, appendix D).

:class:`Robot` wraps a ``pinocchio.Model`` and its ``Data``. Forward
kinematics and the geometric Jacobian are computed in C++ by Pinocchio; this
class validates inputs and exposes them in the thesis's conventions:

* ``fk(q)`` is T_7^0 (3.4), the 4x4 world pose of the frame ``tool``;
* ``jacobian(q)`` is the 6xN geometric Jacobian (D.6) of ``tool``, linear rows
  first, columns in world axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``);
* ``jacobian_augmented(q)`` is J_aug (5.32): J plus the row e_N^T.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._resources import default_urdf_path
from .._validate import MAX_JOINTS, MAX_URDF_BYTES, instance_of, path_like, read_text
from ..errors import InvalidInput, JointLimitViolation, ModelError
from .measures import augment
from .urdf_check import check_urdf, quiet_native_stderr

if TYPE_CHECKING:
    from .dh import DHTable

__all__ = ["Robot", "JointLimits", "Q_MID", "MAX_JOINTS", "MAX_JOINT_VALUE"]


#: Largest |q_i| (rad or m) accepted: beyond it the kinematics' products overflow (a continuous joint stops at 1000 rad).
MAX_JOINT_VALUE = 1e6

#: Mid configuration of (6.3): (0, pi/4, pi/2, -pi/2, pi/4, pi/2, 0.040).
Q_MID = np.array([0.0, np.pi / 4, np.pi / 2, -np.pi / 2, np.pi / 4, np.pi / 2, 0.040])


@dataclass(frozen=True)
class JointLimits:
    """Lower and upper joint limits (rad or m), shape (N,) each."""

    lower: np.ndarray
    upper: np.ndarray

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)


class Robot:
    """A serial robot loaded from a URDF with Pinocchio.

    Args:
        model: A ``pinocchio.Model``.
        tool_frame: Name of the end-effector frame; None picks ``tool`` when the model has
            it (robosculpt's generated URDFs), else the model's last frame (``tool0`` of a UR5,
            ``panda_hand_tcp`` of a Panda).
        source: Where the URDF came from (a path, ``example-robot-data:NAME`` or ``<string>``).
        urdf_text: The URDF itself (recorded in every result file, see :meth:`record`).
        package_dirs: Folders that resolve the URDF's mesh paths (``package://`` or relative).
    """

    def __init__(
        self,
        model: Any,
        tool_frame: str | None = None,
        source: str | None = None,
        urdf_text: str | None = None,
        package_dirs: tuple[str, ...] = (),
    ) -> None:
        import pinocchio as pin

        self._pin = pin
        self.model = instance_of(model, pin.Model, "model", "a pinocchio Model (or use Robot.from_urdf)")
        if not 1 <= model.nq <= MAX_JOINTS:  # before createData: its buffers grow with the joint count squared
            raise ModelError(
                "the URDF has no moving joint" if model.nq < 1 else "the robot has too many joints",
                field="urdf",
                value=model.nq if model.nq else source,
                expected=f"1 to {MAX_JOINTS} joints",
            )
        self.data = model.createData()
        self.source = source
        self.urdf_text = urdf_text
        self.package_dirs = tuple(package_dirs)
        if tool_frame is None:
            tool_frame = "tool" if model.existFrame("tool") else model.frames[model.nframes - 1].name
        if not isinstance(tool_frame, str) or not model.existFrame(tool_frame):
            raise ModelError(
                "the URDF has no such end-effector frame",
                field="tool_frame",
                value=tool_frame,
                expected="one of " + ", ".join(f.name for f in model.frames if f.name != "universe"),
            )
        self.tool_frame = tool_frame
        self.tool_id = model.getFrameId(tool_frame)
        self.nq = model.nq
        if model.nq != model.nv:
            odd = [
                f"{model.names[i]} ({model.joints[i].shortname()})"
                for i in range(1, model.njoints)
                if model.nqs[i] != model.nvs[i]
            ]
            raise ModelError(
                "only revolute and prismatic joints with limits are supported (a continuous, floating or planar joint is not)",
                field="urdf",
                value=", ".join(odd) or source,
                expected="revolute or prismatic joints (a DH table's continuous joint is written with limits)",
            )
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        self.limits = JointLimits(lower, upper)
        self.is_prismatic = np.array([model.joints[i].shortname().startswith("JointModelP") for i in range(1, model.njoints)])
        self._world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    # ------------------------------------------------------------ creation
    @classmethod
    def from_urdf(cls, path: str | os.PathLike[str], tool_frame: str | None = None) -> Robot:
        """Load a URDF file with Pinocchio (its folder resolves relative mesh paths)."""
        import pinocchio as pin

        path = Path(path_like(path, "urdf"))
        text = read_text(path, "urdf", MAX_URDF_BYTES, "URDF file")
        check_urdf(text, str(path))  # before Pinocchio: urdfdom prints to fd 2, and crashes on a cycle
        try:
            with quiet_native_stderr():
                model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ModelError(f"Pinocchio cannot load the URDF: {first}", field="urdf", value=str(path)) from exc
        return cls(model, tool_frame, str(path), text, (str(path.resolve().parent),))

    @classmethod
    def from_urdf_string(
        cls, xml: str, tool_frame: str | None = None, source: str = "<string>", package_dirs: tuple[str, ...] = ()
    ) -> Robot:
        """Build from URDF text (generated or edited designs, or the robot recorded in a result file)."""
        import pinocchio as pin

        if not isinstance(xml, str):
            raise InvalidInput("the URDF must be text", field="urdf", value=type(xml).__name__, expected="a str")
        check_urdf(xml, source)
        try:
            with quiet_native_stderr():
                model = pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ModelError(f"Pinocchio cannot parse the URDF: {first}", field="urdf", value=source) from exc
        return cls(model, tool_frame, source, xml, package_dirs)

    @classmethod
    def from_example_robot_data(cls, name: str, tool_frame: str | None = None) -> Robot:
        """A robot of example-robot-data (``ur5``, ``panda``, ...) by its loader's name."""
        from example_robot_data.robots_loader import ROBOTS

        if name not in ROBOTS:
            raise InvalidInput(
                "no such robot in example-robot-data", field="robot", value=name, expected=", ".join(sorted(ROBOTS))
            )
        loader = ROBOTS[name]
        model_path = loader.model_path
        if model_path is None:
            from example_robot_data.utils import getModelPath

            model_path = getModelPath(os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename))
        if not loader.urdf_filename:
            raise InvalidInput("this example-robot-data model has no URDF", field="robot", value=name)
        urdf = Path(model_path) / loader.path / loader.urdf_subpath / loader.urdf_filename
        robot = cls.from_urdf(urdf, tool_frame)
        robot.source = f"example-robot-data:{name}"
        robot.package_dirs = (str(Path(model_path).resolve().parent.parent), str(urdf.parent))
        return robot

    @classmethod
    def default(cls) -> Robot:
        """The committed RoBoSculpt model ``urdf/robosculpt.urdf``."""
        return cls.from_urdf(default_urdf_path())

    @classmethod
    def from_dh(cls, table: DHTable) -> Robot:
        """Build from a :class:`~robosculpt.model.DHTable` (via its URDF)."""
        from .urdf_gen import dh_to_urdf

        return cls.from_urdf_string(dh_to_urdf(table), source=f"<DH table {table.name}>")

    # ---------------------------------------------------------- identity
    @property
    def sha256(self) -> str:
        """sha256 of the URDF text (UTF-8): the robot's identity in result files."""
        import hashlib

        if self.urdf_text is None:
            raise ModelError("the robot was built without its URDF text", field="urdf", value=self.source)
        return hashlib.sha256(self.urdf_text.encode("utf-8")).hexdigest()

    @property
    def is_robosculpt(self) -> bool:
        """True for a RoBoSculpt-like design: 7 joints, the last prismatic (the thesis's layout)."""
        return self.nq == 7 and bool(self.is_prismatic[-1]) and bool(np.all(~self.is_prismatic[:-1]))

    @property
    def q_mid(self) -> np.ndarray:
        """q_mid of (6.3) for RoBoSculpt's layout, else the middle of the URDF's limits."""
        return Q_MID.copy() if self.is_robosculpt else self.limits.mid

    def geometry(self, kind: str) -> Any:
        """The URDF's ``"collision"`` or ``"visual"`` geometry as a ``pinocchio.GeometryModel``."""
        pin = self._pin
        types = {"collision": pin.GeometryType.COLLISION, "visual": pin.GeometryType.VISUAL}
        if kind not in types:
            raise InvalidInput("unknown geometry kind", field="kind", value=kind, expected="'collision' or 'visual'")
        if self.urdf_text is None:
            raise ModelError("the robot was built without its URDF text", field="urdf", value=self.source)
        try:
            with quiet_native_stderr():
                return pin.buildGeomFromUrdfString(self.model, self.urdf_text, types[kind], package_dirs=list(self.package_dirs))
        except (RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ModelError(f"Pinocchio cannot build the {kind} geometry: {first}", field="urdf", value=self.source) from exc

    # ---------------------------------------------------------- validation
    def check_q(self, q: ArrayLike, *, within_limits: bool = False, field: str = "q", tol: float = 1e-9) -> np.ndarray:
        """Return q as a float array of length nq, or raise a clear error.

        Args:
            q: Joint vector (rad for revolute joints, m for prismatic).
            within_limits: Also require the joint limits (with ``tol``).
        """
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInput("must be numeric", field=field, value=q) from exc
        if arr.shape != (self.nq,):
            raise InvalidInput("has the wrong length", field=field, value=arr.shape, expected=f"({self.nq},)")
        if not np.all(np.isfinite(arr)):
            raise InvalidInput("must be finite", field=field, value=arr.tolist())
        big = np.flatnonzero(np.abs(arr) > MAX_JOINT_VALUE)
        if big.size:
            k = int(big[0])
            raise InvalidInput(
                "joint value too large",
                field=f"{field}[{k}] ({self.joint_names[k]})",
                value=float(arr[k]),
                expected=f"|q| <= {MAX_JOINT_VALUE:g} (rad or m)",
            )
        if within_limits:
            bad = np.flatnonzero((arr < self.limits.lower - tol) | (arr > self.limits.upper + tol))
            if bad.size:
                k = int(bad[0])
                raise JointLimitViolation(
                    "joint value outside its limits",
                    field=f"{field}[{k}] ({self.joint_names[k]})",
                    value=float(arr[k]),
                    expected=f"[{self.limits.lower[k]:.6g}, {self.limits.upper[k]:.6g}]",
                )
        return arr

    # ---------------------------------------------------------- kinematics
    def fk(self, q: ArrayLike) -> np.ndarray:
        """T_7^0 (3.4): 4x4 world pose of the tool frame at q."""
        q = self.check_q(q)
        self._pin.forwardKinematics(self.model, self.data, q)
        return self._pin.updateFramePlacement(self.model, self.data, self.tool_id).homogeneous

    def frame_pose(self, q: ArrayLike, name: str) -> np.ndarray:
        """4x4 world pose of any frame of the model (``link3``, ``frame6``, ``tool``...)."""
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise InvalidInput("no such frame", field="frame", value=name, expected="one of " + ", ".join(self.frame_names))
        q = self.check_q(q)
        pin = self._pin
        fid = self.model.getFrameId(name)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def frame_poses(self, q: ArrayLike, names: Iterable[str]) -> dict[str, np.ndarray]:
        """World poses of several frames at one q (one FK pass)."""
        names = list(names)
        for n in names:  # an unknown name would index past Pinocchio's frame array
            if not isinstance(n, str) or not self.model.existFrame(n):
                raise InvalidInput("no such frame", field="frame", value=n, expected="one of " + ", ".join(self.frame_names))
        q = self.check_q(q)
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, q)
        return {n: pin.updateFramePlacement(self.model, self.data, self.model.getFrameId(n)).homogeneous for n in names}

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.model.frames)

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """Geometric Jacobian (D.6) of the tool: 6xN, linear rows first, world axes."""
        q = self.check_q(q)
        J = self._pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, self._world)
        return J if self.nq > 1 else np.reshape(J, (6, 1))  # Pinocchio returns a 1-joint Jacobian as (6,)

    def jacobian_augmented(self, q: ArrayLike) -> np.ndarray:
        """J_aug (5.32): the geometric Jacobian plus the row [0 ... 0 1] of the last joint."""
        return augment(self.jacobian(q))

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool pose and Jacobian from one Pinocchio pass (no validation: hot paths)."""
        J = self._pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, self._world)
        return self.data.oMf[self.tool_id].homogeneous, J if self.nq > 1 else np.reshape(J, (6, 1))

    def wrap(self, q: ArrayLike) -> np.ndarray:
        """Wrap revolute angles by multiples of 2 pi into their limits where possible."""
        q = np.array(q, dtype=float)
        rev = ~self.is_prismatic
        lo, hi = self.limits.lower[rev], self.limits.upper[rev]
        x = q[rev]
        k = np.ceil((lo - x) / (2 * np.pi))
        x = x + 2 * np.pi * np.maximum(k, 0)
        k = np.ceil((x - hi) / (2 * np.pi))
        x = x - 2 * np.pi * np.maximum(k, 0)
        q[rev] = x
        return q

    def summary(self) -> str:
        """A short human-readable description of the model."""
        lines = [f"robot: {self.model.name} ({self.source})", f"joints: {self.nq}, tool frame: {self.tool_frame}"]
        width = max(10, *(len(n) for n in self.joint_names))
        for k, name in enumerate(self.joint_names):
            kind = "prismatic" if self.is_prismatic[k] else "revolute"
            unit = "m" if self.is_prismatic[k] else "rad"
            lines.append(f"  {name:{width}s} {kind:9s} [{self.limits.lower[k]: .4f}, {self.limits.upper[k]: .4f}] {unit}")
        return "\n".join(lines)
