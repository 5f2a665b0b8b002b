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
    a = 0.0
    alpha = 1.5707963267948966
    lower = -3.141592653589793
    upper = 3.141592653589793

:func:`robosculpt.model.urdf_gen.dh_to_urdf` turns a table into a URDF (its layout is
documented there); :meth:`DHTable.fk` is the plain DH product (3.4), a reference for tests.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import check_keys, finite_number, finite_vector
from ..errors import InvalidInput
from ..io import atomic_write_text
from .rotations import rot_x, rot_z, rpy_to_matrix

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["DHJoint", "DHTable", "Placement", "dh_transform", "CONVENTIONS", "JOINT_TYPES"]

CONVENTIONS = ("standard", "modified")
JOINT_TYPES = ("revolute", "prismatic")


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
    """One row of a DH table (Table 3.1). Angles in rad, lengths in m."""

    name: str
    type: str
    theta: float
    d: float
    a: float
    alpha: float
    lower: float
    upper: float

    def transform(self, q: float, convention: str = "standard") -> np.ndarray:
        """The 4x4 transform T_i^{i-1} of this row at joint value ``q``."""
        theta = self.theta + (q if self.type == "revolute" else 0.0)
        d = self.d + (q if self.type == "prismatic" else 0.0)
        return dh_transform(theta, d, self.a, self.alpha, convention)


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


_JOINT_KEYS = {"name", "type", "theta", "d", "a", "alpha", "lower", "upper"}
_TOP_KEYS = {"convention", "base", "tool", "joint", "name"}


def _placement(table: Any, where: str) -> Placement:
    if table is None:
        return Placement()
    if not isinstance(table, dict):
        raise InvalidInput("must be a table with xyz and rpy", field=where, value=table)
    check_keys(table, {"xyz", "rpy"}, where)
    xyz = finite_vector(table.get("xyz", [0.0, 0.0, 0.0]), f"{where}.xyz", 3)
    rpy = finite_vector(table.get("rpy", [0.0, 0.0, 0.0]), f"{where}.rpy", 3)
    return Placement((float(xyz[0]), float(xyz[1]), float(xyz[2])), (float(rpy[0]), float(rpy[1]), float(rpy[2])))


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
        if self.convention not in CONVENTIONS:
            raise InvalidInput(
                "unknown DH convention", field="convention", value=self.convention, expected="'standard' or 'modified'"
            )
        if not self.joints:
            raise InvalidInput("the table has no joints", field="joint", expected="at least one [[joint]]")
        seen: set[str] = set()
        for i, j in enumerate(self.joints):
            where = f"joint[{i}] ({j.name!r})"
            if not isinstance(j.name, str) or not j.name:
                raise InvalidInput("needs a non-empty name", field=f"joint[{i}].name", value=j.name)
            if j.name in seen:
                raise InvalidInput("duplicate joint name", field=f"joint[{i}].name", value=j.name)
            seen.add(j.name)
            if j.type not in JOINT_TYPES:
                raise InvalidInput(
                    "unknown joint type", field=f"{where}.type", value=j.type, expected="'revolute' or 'prismatic'"
                )
            for key in ("theta", "d", "a", "alpha", "lower", "upper"):
                finite_number(getattr(j, key), f"{where}.{key}")
            if not j.lower < j.upper:
                raise InvalidInput(
                    "lower limit must be below upper limit",
                    field=f"{where}.lower",
                    value=(j.lower, j.upper),
                    expected="lower < upper",
                )

    # ---------------------------------------------------------------- I/O
    @classmethod
    def from_dict(cls, data: dict) -> DHTable:
        """Build from the parsed TOML document, validating every field."""
        if not isinstance(data, dict):
            raise InvalidInput("a DH table must be a TOML document", value=type(data).__name__)
        check_keys(data, _TOP_KEYS, "")
        convention = data.get("convention", "standard")
        rows = data.get("joint")
        if rows is None or (isinstance(rows, list) and not rows):
            raise InvalidInput("the table has no joints", field="joint", expected="at least one [[joint]]")
        if not isinstance(rows, list):
            raise InvalidInput("must be an array of tables [[joint]]", field="joint", value=rows)
        joints = []
        for i, row in enumerate(rows):
            if not isinstance(row, dict):
                raise InvalidInput("must be a table", field=f"joint[{i}]", value=row)
            check_keys(row, _JOINT_KEYS, f"joint[{i}]")
            name = row.get("name", f"joint{i + 1}")
            where = f"joint[{i}] ({name!r})"
            for key in ("type", "d", "a", "alpha", "lower", "upper"):
                if key not in row:
                    raise InvalidInput("missing field", field=f"{where}.{key}")
            values = {k: finite_number(row[k], f"{where}.{k}") for k in ("d", "a", "alpha", "lower", "upper")}
            values["theta"] = finite_number(row.get("theta", 0.0), f"{where}.theta")
            joints.append(DHJoint(name=name, type=row["type"], **values))
        return cls(
            joints=tuple(joints),
            convention=convention,
            base=_placement(data.get("base"), "base"),
            tool=_placement(data.get("tool"), "tool"),
            name=str(data.get("name", "robosculpt")),
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> DHTable:
        """Load and validate a DH table TOML file."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError as exc:
            raise InvalidInput("no such DH table file", field="table", value=str(path)) from exc
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInput(f"not valid TOML: {exc}", field=str(path)) from exc
        except OSError as exc:
            raise InvalidInput(f"cannot read: {exc.strerror}", field="table", value=str(path)) from exc
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        """The TOML document as a dict (inverse of :meth:`from_dict`)."""
        doc: dict = {"name": self.name, "convention": self.convention}
        doc["base"] = {"xyz": list(self.base.xyz), "rpy": list(self.base.rpy)}
        doc["tool"] = {"xyz": list(self.tool.xyz), "rpy": list(self.tool.rpy)}
        doc["joint"] = [
            {
                "name": j.name,
                "type": j.type,
                "theta": j.theta,
                "d": j.d,
                "a": j.a,
                "alpha": j.alpha,
                "lower": j.lower,
                "upper": j.upper,
            }
            for j in self.joints
        ]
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
        """A copy with some fields of joint ``name`` replaced (for design sweeps)."""
        if name not in self.joint_names:
            raise InvalidInput("no such joint", field="joint", value=name, expected=", ".join(self.joint_names))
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
