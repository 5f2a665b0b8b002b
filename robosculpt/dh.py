"""Denavit-Hartenberg tables as data, and their conversion to URDF (section 3.1, B.2).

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

URDF layout written by :func:`dh_to_urdf` (N joints):

* links ``world`` → (fixed ``base_fixed``, the ``[base]`` transform) → ``base_link``
  = DH frame 0;
* joint ``joint_i`` (name from the table) moves link ``link{i}``. In the
  modified convention ``link{i}`` *is* DH frame i. In the standard convention
  the joint acts about z_{i-1}, before the constant ``Tx(a_i) Rx(alpha_i)``, so
  ``link{i}`` is the frame ``F_{i-1} Rz(theta_i + q_i) Tz(d_i)`` and the constant
  part is carried by the origin of the next joint;
* every DH frame i is also a massless link ``frame{i}`` (fixed joint
  ``frame{i}_fixed``), so ``frame6`` is the base of the prismatic joint
  (section 4.1.4) in both conventions;
* ``tool`` is ``frame{N}`` followed by the ``[tool]`` transform: the end
  effector (frame 7 of the thesis when ``[tool]`` is the identity).

Each ``link{i}`` has a cylinder from its origin to the next joint's origin
(the d and a offsets) and, for revolute joints, a housing cylinder on the
joint axis, as visual and collision geometry.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ._validate import check_keys, finite_number, finite_vector
from .errors import InvalidInput
from .rotations import matrix_to_rpy, rot_x, rot_z, rpy_to_matrix

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["DHJoint", "DHTable", "Placement", "dh_to_urdf", "write_urdf", "dh_transform"]

CONVENTIONS = ("standard", "modified")
JOINT_TYPES = ("revolute", "prismatic")

#: Radius (m) of the link cylinders and of the joint housings (length HOUSING_LENGTH) in the generated URDF.
LINK_RADIUS = 0.010
HOUSING_RADIUS = 0.012
HOUSING_LENGTH = 0.024
#: The last (prismatic) link is drawn as the exposed tool: a shaft of TOOL_LENGTH ending at the tip. The
#: telescoping part that slides inside the supporting link is not modelled (it cannot collide with it).
TOOL_RADIUS = 0.003
TOOL_LENGTH = 0.025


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


def _placement(table, where: str) -> Placement:
    if table is None:
        return Placement()
    if not isinstance(table, dict):
        raise InvalidInput("must be a table with xyz and rpy", field=where, value=table)
    check_keys(table, {"xyz", "rpy"}, where)
    xyz = finite_vector(table.get("xyz", [0.0, 0.0, 0.0]), f"{where}.xyz", 3)
    rpy = finite_vector(table.get("rpy", [0.0, 0.0, 0.0]), f"{where}.rpy", 3)
    return Placement(tuple(map(float, xyz)), tuple(map(float, rpy)))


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

    def with_joint(self, name: str, **changes) -> DHTable:
        """A copy with some fields of joint ``name`` replaced (for design sweeps)."""
        if name not in self.joint_names:
            raise InvalidInput("no such joint", field="joint", value=name, expected=", ".join(self.joint_names))
        joints = tuple(replace(j, **changes) if j.name == name else j for j in self.joints)
        return replace(self, joints=joints)

    def frames(self, q) -> list[np.ndarray]:
        """World poses of DH frames 0..N (4x4 each) by the plain DH product (3.4)."""
        q = np.asarray(q, dtype=float)
        T = self.base.matrix()
        out = [T]
        for j, qi in zip(self.joints, q, strict=True):
            T = T @ j.transform(qi, self.convention)
            out.append(T)
        return out

    def fk(self, q) -> np.ndarray:
        """World pose (4x4) of the tool frame by the plain DH product, a reference."""
        return self.frames(q)[-1] @ self.tool.matrix()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise InvalidInput("output folder does not exist", field="output", value=str(path.parent))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# -------------------------------------------------------------------- URDF
def _fmt(x: float) -> str:
    x = 0.0 if abs(x) < 1e-15 else float(x)
    return repr(x)


def _origin(parent: ET.Element, T: np.ndarray) -> None:
    rpy = matrix_to_rpy(T[:3, :3])
    ET.SubElement(parent, "origin", xyz=" ".join(_fmt(v) for v in T[:3, 3]), rpy=" ".join(_fmt(v) for v in rpy))


def _segment_cylinder(link: ET.Element, end: np.ndarray, radius: float, rgba: str, name: str) -> None:
    """Visual + collision cylinder from the link origin to ``end`` (link frame)."""
    length = float(np.linalg.norm(end))
    if length < 1e-6:
        return
    axis = end / length
    # rotation taking z to axis
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    s, c = np.linalg.norm(v), float(z @ axis)
    if s < 1e-12:
        R = np.eye(3) if c > 0 else rot_x(math.pi)
    else:
        k = v / s
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + s * K + (1 - c) * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = 0.5 * end
    _cylinder(link, T, radius, length, rgba, name)


def _cylinder(link: ET.Element, T: np.ndarray, radius: float, length: float, rgba: str, name: str) -> None:
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag, name=f"{name}")
        _origin(el, T)
        geom = ET.SubElement(el, "geometry")
        ET.SubElement(geom, "cylinder", radius=_fmt(radius), length=_fmt(length))
        if tag == "visual":
            mat = ET.SubElement(el, "material", name=f"{name}_material")
            ET.SubElement(mat, "color", rgba=rgba)


def _inertial(link: ET.Element, mass: float = 0.1) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_fmt(mass))
    ET.SubElement(inertial, "inertia", ixx="1e-4", ixy="0", ixz="0", iyy="1e-4", iyz="0", izz="1e-4")


def _fixed(robot: ET.Element, name: str, parent: str, child: str, T: np.ndarray) -> None:
    j = ET.SubElement(robot, "joint", name=name, type="fixed")
    _origin(j, T)
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)


_LINK_RGBA = ("0.75 0.75 0.78 1", "0.25 0.45 0.80 1")


def dh_to_urdf(table: DHTable) -> str:
    """The URDF (as a string) of a DH table; layout in the module docstring."""
    std = table.convention == "standard"
    robot = ET.Element("robot", name=table.name)
    ET.SubElement(robot, "link", name="world")
    base = ET.SubElement(robot, "link", name="base_link")
    _inertial(base, 1.0)
    _fixed(robot, "base_fixed", "world", "base_link", table.base.matrix())

    n = table.n
    # Constant transform between link{i} and DH frame i (identity for modified DH).
    post = []
    for j in table.joints:
        P = np.eye(4)
        if std:
            P[:3, :3] = rot_x(j.alpha)
            P[0, 3] = j.a
        post.append(P)

    def origin_of(i: int) -> np.ndarray:
        """Origin of joint i (0-based) in its parent link's frame."""
        j = table.joints[i]
        theta = j.theta
        d = j.d
        if std:
            A = post[i - 1] if i > 0 else np.eye(4)
            return A @ dh_transform(theta, d, 0.0, 0.0, "standard")
        return dh_transform(theta, d, j.a, j.alpha, "modified")

    parent = "base_link"
    base_segment = origin_of(0)[:3, 3]
    _segment_cylinder(base, base_segment, LINK_RADIUS, _LINK_RGBA[0], "base_segment")
    for i, j in enumerate(table.joints):
        child = f"link{i + 1}"
        link = ET.SubElement(robot, "link", name=child)
        _inertial(link)
        rgba = _LINK_RGBA[(i + 1) % 2]
        if j.type == "revolute":
            T = np.eye(4)
            _cylinder(link, T, HOUSING_RADIUS, HOUSING_LENGTH, rgba, f"{child}_housing")
        if i + 1 < n:
            _segment_cylinder(link, origin_of(i + 1)[:3, 3], LINK_RADIUS, rgba, f"{child}_segment")
        elif j.type == "prismatic":
            # the exposed tool shaft, ending at the tool tip (link origin)
            T = np.eye(4)
            T[2, 3] = -0.5 * TOOL_LENGTH
            _cylinder(link, T, TOOL_RADIUS, TOOL_LENGTH, "0.85 0.65 0.20 1", f"{child}_tool")
        kind = "revolute" if j.type == "revolute" else "prismatic"
        joint = ET.SubElement(robot, "joint", name=j.name, type=kind)
        _origin(joint, origin_of(i))
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=_fmt(j.lower), upper=_fmt(j.upper), effort="100", velocity="10")
        ET.SubElement(robot, "link", name=f"frame{i + 1}")
        _fixed(robot, f"frame{i + 1}_fixed", child, f"frame{i + 1}", post[i])
        parent = child
    ET.SubElement(robot, "link", name="frame0")
    _fixed(robot, "frame0_fixed", "base_link", "frame0", np.eye(4))
    ET.SubElement(robot, "link", name="tool")
    _fixed(robot, "tool_fixed", f"frame{n}", "tool", table.tool.matrix())
    ET.indent(robot, space="  ")
    header = (
        '<?xml version="1.0"?>\n'
        f"<!-- Generated by robosculpt from a DH table ({table.convention} convention). "
        "Edit the TOML and regenerate with `robosculpt dh2urdf`. -->\n"
    )
    return header + ET.tostring(robot, encoding="unicode") + "\n"


def write_urdf(table: DHTable, path: str | os.PathLike) -> Path:
    """Write :func:`dh_to_urdf` of ``table`` to ``path`` atomically."""
    atomic_write_text(path, dh_to_urdf(table))
    return Path(path)


def default_table_path() -> Path:
    """Path of the committed design table ``urdf/robosculpt_dh.toml``."""
    from .model import data_dir

    return data_dir() / "robosculpt_dh.toml"


__all__ += ["atomic_write_text", "default_table_path"]
