"""Denavit-Hartenberg tables as data: rows, conventions, TOML load/save (section 3.1, B.2).

The design of the robot lives in a TOML file (``urdf/robosculpt_dh.toml``)::

    convention = "standard"   # T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), (3.1)
                              # or "modified" (Craig): T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
    [base]                    # optional world -> base transform
    xyz = [0, 0, 0]
    rpy = [0, 0, 0]
    [tool]                    # optional transform after frame N
    xyz = [0, 0, 0]
    rpy = [0, 0, 0]
    [[joint]]
    name = "joint1"
    type = "revolute"         # or "prismatic"
    theta = 0.0               # rad, added to q for revolute joints
    d = 0.070                 # m, added to q for prismatic joints
    a = 0.0                   # m
    alpha = 1.5707963267948966  # rad
    lower = -3.141592653589793  # rad (revolute) or m (prismatic)
    upper = 3.141592653589793
    flip = false              # optional: true moves the joint about -z (see below)
    continuous = false        # optional, revolute only: true for a joint without limits

Optional fields of a row:

* ``flip = true``: the joint moves about -z_{i-1} (standard) or -z_i (modified), the
  URDF axis ``0 0 -1``: q enters the row with the opposite sign, theta_i = theta - q
  (revolute) or d_i = d - q (prismatic), in :meth:`DHJoint.transform`, :meth:`DHTable.fk`
  and the URDF alike. For a motor mounted the other way round, without changing the frames.
* ``continuous = true`` (revolute rows): the joint turns without end; ``lower`` and
  ``upper`` must then be left out. Pinocchio models a URDF ``continuous`` joint by
  (cos q, sin q) (nq = 2, nv = 1), which breaks q as a plain vector of angles (the IK
  integrates q += q' dt, :class:`~robosculpt.model.Robot` requires nq == nv), so the URDF gets
  ``type="revolute"`` with the limits -/+ :data:`CONTINUOUS_LIMIT` = 1000 rad (159 turns)
  standing for none, and Pinocchio's ``lowerPositionLimit``/``upperPositionLimit`` are
  exactly those. Large, so that no run reaches them (the IK stops at a joint limit);
  finite, so that the limits' middle (0, a robot's q_mid) and range stay numbers (the
  workspace sampler caps revolute ranges at +-pi; random IK starts, uniform over 318
  turns, are uniform on the circle); not larger, so that angles keep a resolution of
  1e-13 rad. q is not wrapped to [-pi, pi] (Robot.wrap leaves it as it is).

Joint names must be unique and must not clash with the names the URDF generator writes
(``world``, ``universe``, ``base_link``, ``base_fixed``, ``tool``, ``tool_fixed``, ``link<N>``,
``frame<N>``, ``frame<N>_fixed``): Pinocchio puts joints and links into one list of frames.

:func:`robosculpt.model.urdf_gen.dh_to_urdf` turns a table into a URDF (its layout is
documented there); :meth:`DHTable.fk` is the plain DH product (3.4), a reference for tests.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import MAX_TOML_BYTES, finite_number, instance_of, parse_toml, read_text
from ..errors import InvalidInput
from ..io import atomic_write_text
from .dh_file import MAX_LENGTH, JointRow, read_dh_file
from .rotations import rot_x, rot_z, rpy_to_matrix

__all__ = ["DHJoint", "DHTable", "Placement", "dh_transform", "CONVENTIONS", "JOINT_TYPES", "CONTINUOUS_LIMIT"]

CONVENTIONS = ("standard", "modified")
JOINT_TYPES = ("revolute", "prismatic")
#: The URDF limits (rad, -/+) of a ``continuous = true`` joint, which stand for none (module docstring).
CONTINUOUS_LIMIT = 1000.0
#: Names :func:`~robosculpt.model.dh_to_urdf` gives to links and fixed joints (and Pinocchio's root).
_RESERVED = re.compile(r"(world|universe|base_link|base_fixed|tool|tool_fixed|link\d+|frame\d+|frame\d+_fixed)")
_MAX_LENGTH_TEXT = f"at most {MAX_LENGTH:g} m in magnitude"
_RESERVED_TEXT = "not world, universe, base_link, base_fixed, tool, tool_fixed, link<N>, frame<N> or frame<N>_fixed"


@dataclass(frozen=True)
class Placement:
    """A fixed transform given as URDF ``xyz`` (m) and ``rpy`` (rad)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """4x4 homogeneous transform."""
        T = np.eye(4)
        T[:3, :3] = rpy_to_matrix(self.rpy)
        T[:3, 3] = self.xyz
        return T

    def is_identity(self) -> bool:
        return not any(self.xyz) and not any(self.rpy)


@dataclass(frozen=True)
class DHJoint:
    """One row of a DH table (Table 3.1). Angles in rad, lengths in m.

    Attributes:
        name: The URDF joint name.
        type: ``"revolute"`` (q_i = theta_i) or ``"prismatic"`` (q_i = d_i).
        theta: Constant offset (rad) of theta_i.
        d: Constant offset (m) of d_i.
        a: a_i (m); Craig's a_{i-1} in the modified convention.
        alpha: alpha_i (rad); Craig's alpha_{i-1} in the modified convention.
        lower: Lower limit of q_i (rad or m); -CONTINUOUS_LIMIT for a continuous joint.
        upper: Upper limit of q_i (rad or m); CONTINUOUS_LIMIT for a continuous joint.
        flip: The joint moves about -z: q enters with the opposite sign.
        continuous: A revolute joint without limits (see :func:`DHJoint.continuous_revolute`).
    """

    name: str
    type: str
    theta: float
    d: float
    a: float
    alpha: float
    lower: float
    upper: float
    flip: bool = False
    continuous: bool = False

    @classmethod
    def continuous_revolute(cls, name: str, theta: float, d: float, a: float, alpha: float, *, flip: bool = False) -> DHJoint:
        """A revolute row without limits (URDF limits -/+ CONTINUOUS_LIMIT rad)."""
        return cls(name, "revolute", theta, d, a, alpha, -CONTINUOUS_LIMIT, CONTINUOUS_LIMIT, flip, True)

    @property
    def sign(self) -> float:
        """+1, or -1 for a flipped joint: the joint moves about sign * z."""
        return -1.0 if self.flip else 1.0

    def transform(self, q: float, convention: str = "standard") -> np.ndarray:
        """The 4x4 transform T_i^{i-1} (3.1) of this row at joint value ``q`` (rad or m)."""
        s = -q if self.flip else q
        if self.type == "revolute":
            return dh_transform(self.theta + s, self.d, self.a, self.alpha, convention)
        return dh_transform(self.theta, self.d + s, self.a, self.alpha, convention)


def dh_transform(theta: float, d: float, a: float, alpha: float, convention: str = "standard") -> np.ndarray:
    """T_i^{i-1} of (3.1) (standard) or Craig's modified form.

    Standard: ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``. Modified:
    ``Rx(alpha) Tx(a) Rz(theta) Tz(d)`` where (a, alpha) are Craig's a_{i-1}, alpha_{i-1}.
    """
    T_rz = np.eye(4)
    T_rz[:3, :3] = rot_z(theta)
    T_rz[2, 3] = d
    T_rx = np.eye(4)
    T_rx[:3, :3] = rot_x(alpha)
    T_rx[0, 3] = a
    return T_rz @ T_rx if convention == "standard" else T_rx @ T_rz


def _row_dict(j: DHJoint) -> dict:
    """The TOML ``[[joint]]`` row of ``j``: ``flip`` and ``continuous`` only when true, no limits when continuous."""
    row: dict = {"name": j.name, "type": j.type, "theta": j.theta, "d": j.d, "a": j.a, "alpha": j.alpha}
    if j.continuous:
        row["continuous"] = True
    else:
        row["lower"], row["upper"] = j.lower, j.upper
    if j.flip:
        row["flip"] = True
    return row


def _check_joint(i: int, j: DHJoint, seen: set[str]) -> None:
    """Validate row ``i`` (``seen``: the names of the rows before it), naming the field."""
    if not isinstance(j.name, str) or not j.name:
        raise InvalidInput("needs a non-empty name", field=f"joint[{i}].name", value=j.name)
    if _RESERVED.fullmatch(j.name):
        raise InvalidInput(
            "clashes with a link or joint name of the generated URDF",
            field=f"joint[{i}].name",
            value=j.name,
            expected=_RESERVED_TEXT,
        )
    if j.name in seen:
        raise InvalidInput("duplicate joint name", field=f"joint[{i}].name", value=j.name)
    seen.add(j.name)
    where = f"joint[{i}] ({j.name!r})"
    if j.type not in JOINT_TYPES:
        raise InvalidInput("unknown joint type", field=f"{where}.type", value=j.type, expected="'revolute' or 'prismatic'")
    for key in ("theta", "d", "a", "alpha", "lower", "upper"):
        finite_number(getattr(j, key), f"{where}.{key}")
    for key in ("d", "a"):
        if abs(getattr(j, key)) > MAX_LENGTH:
            raise InvalidInput("length too large", field=f"{where}.{key}", value=getattr(j, key), expected=_MAX_LENGTH_TEXT)
    for key in ("flip", "continuous"):
        if not isinstance(getattr(j, key), bool):
            raise InvalidInput("must be true or false", field=f"{where}.{key}", value=getattr(j, key))
    if j.continuous:
        if j.type != "revolute":
            raise InvalidInput("only a revolute joint can be continuous", field=f"{where}.continuous", value=True)
        if (j.lower, j.upper) != (-CONTINUOUS_LIMIT, CONTINUOUS_LIMIT):
            raise InvalidInput(
                "a continuous joint has no limits",
                field=f"{where}.lower",
                value=(j.lower, j.upper),
                expected=f"lower and upper left out (they stand at -/+{CONTINUOUS_LIMIT:g} rad)",
            )
    elif not j.lower < j.upper:
        raise InvalidInput(
            "lower limit must be below upper limit", field=f"{where}.lower", value=(j.lower, j.upper), expected="lower < upper"
        )


def _joint(i: int, row: JointRow) -> DHJoint:
    """Row ``i`` of the file as a :class:`DHJoint`: a continuous joint's limits are -/+ CONTINUOUS_LIMIT, and only its."""
    name = row.name if row.name is not None else f"joint{i + 1}"
    where = f"joint[{i}] ({name!r})"
    limits = {"lower": row.lower, "upper": row.upper}
    for key, limit in limits.items():
        if row.continuous and limit is not None:
            raise InvalidInput(
                "a continuous joint has no limits", field=f"{where}.{key}", value=limit, expected="no lower or upper"
            )
        if not row.continuous and limit is None:
            raise InvalidInput("missing field", field=f"{where}.{key}")
    lower, upper = (-CONTINUOUS_LIMIT, CONTINUOUS_LIMIT) if row.continuous else (row.lower, row.upper)
    return DHJoint(name, row.type, row.theta, row.d, row.a, row.alpha, float(lower), float(upper), row.flip, row.continuous)  # type: ignore[arg-type]


@dataclass(frozen=True)
class DHTable:
    """A serial chain of revolute and prismatic joints in DH form.

    Attributes:
        joints: The rows, base to tip.
        convention: ``"standard"`` (3.1) or ``"modified"`` (Craig).
        base: World → frame 0 transform.
        tool: Frame N → tool transform.
        name: Robot name written into the URDF.
    """

    joints: tuple[DHJoint, ...]
    convention: str = "standard"
    base: Placement = field(default_factory=Placement)
    tool: Placement = field(default_factory=Placement)
    name: str = "robosculpt"

    def __post_init__(self) -> None:
        instance_of(self.joints, (tuple, list), "joints", "a sequence of DHJoint")
        for i, j in enumerate(self.joints):
            instance_of(j, DHJoint, f"joints[{i}]", "a DHJoint")
        if self.convention not in CONVENTIONS:
            raise InvalidInput(
                "unknown DH convention", field="convention", value=self.convention, expected="'standard' or 'modified'"
            )
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInput("must be a non-empty string", field="name", value=self.name, expected="a robot name")
        if not self.joints:
            raise InvalidInput("the table has no joints", field="joint", expected="at least one [[joint]]")
        seen: set[str] = set()
        for i, j in enumerate(self.joints):
            _check_joint(i, j, seen)

    # ---------------------------------------------------------------- I/O
    @classmethod
    def from_dict(cls, data: dict) -> DHTable:
        """Build from the parsed TOML document: its keys typed (:func:`~.dh_file.read_dh_file`), then the rows."""
        doc = read_dh_file(data)
        return cls(
            joints=tuple(_joint(i, row) for i, row in enumerate(doc.joint)),
            convention=doc.convention,
            base=Placement(tuple(map(float, doc.base.xyz)), tuple(map(float, doc.base.rpy))),  # type: ignore[arg-type]
            tool=Placement(tuple(map(float, doc.tool.xyz)), tuple(map(float, doc.tool.rpy))),  # type: ignore[arg-type]
            name=doc.name,
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> DHTable:
        """Load and validate a DH table TOML file (a regular UTF-8 file of at most 1 MiB)."""
        text = read_text(path, "table", MAX_TOML_BYTES, "DH table")
        data = parse_toml(text, str(path))
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        """The TOML document as a dict (inverse of :meth:`from_dict`)."""
        doc: dict = {"name": self.name, "convention": self.convention}
        doc["base"] = {"xyz": list(self.base.xyz), "rpy": list(self.base.rpy)}
        doc["tool"] = {"xyz": list(self.tool.xyz), "rpy": list(self.tool.rpy)}
        doc["joint"] = [_row_dict(j) for j in self.joints]
        return doc

    def save(self, path: str | os.PathLike) -> None:
        """Write the table as TOML, atomically."""
        import tomli_w

        atomic_write_text(path, tomli_w.dumps(self.to_dict()))

    # ---------------------------------------------------------- kinematics
    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def with_joint(self, name: str, **changes: Any) -> DHTable:
        """A copy with some fields of joint ``name`` replaced (for design sweeps), validated.

        ``continuous=True`` sets the limits to -/+ CONTINUOUS_LIMIT; ``continuous=False`` of a
        continuous joint needs ``lower`` and ``upper``.

        Raises:
            InvalidInput: no such joint, no such field, or a value the table rejects.
        """
        if name not in self.joint_names:
            raise InvalidInput("no such joint", field="joint", value=name, expected="one of " + ", ".join(self.joint_names))
        fields = set(DHJoint.__dataclass_fields__)
        for key in changes:
            if key not in fields:
                raise InvalidInput("no such DH field", field=key, expected="one of " + ", ".join(DHJoint.__dataclass_fields__))
        old = self.joints[self.joint_names.index(name)]
        if changes.get("continuous") is True and not old.continuous:
            changes.setdefault("lower", -CONTINUOUS_LIMIT)
            changes.setdefault("upper", CONTINUOUS_LIMIT)
        if changes.get("continuous") is False and old.continuous and not {"lower", "upper"} <= set(changes):
            raise InvalidInput(
                "a joint that is no longer continuous needs limits", field=f"{name}.lower", expected="lower and upper"
            )
        joints = tuple(replace(j, **changes) if j.name == name else j for j in self.joints)
        return replace(self, joints=joints)

    def frames(self, q: ArrayLike) -> list[np.ndarray]:
        """World poses of DH frames 0..N (4x4 each) by the plain DH product (3.4)."""
        q = np.asarray(q, dtype=float)
        T = self.base.matrix()
        out = [T]
        for j, qi in zip(self.joints, q, strict=True):
            T = T @ j.transform(qi, self.convention)
            out.append(T)
        return out

    def fk(self, q: ArrayLike) -> np.ndarray:
        """World pose (4x4) of the tool frame by the plain DH product, a reference."""
        return self.frames(q)[-1] @ self.tool.matrix()
