"""A URDF's XML checked before Pinocchio (urdfdom) or yourdfpy sees it, and their stderr kept quiet.

urdfdom, inside Pinocchio, prints ``Error: ...`` lines straight to the process's stderr (file
descriptor 2) for every URDF it refuses, loads some broken ones anyway (a link whose inertial or
visual element it cannot parse is kept without it) and crashes on a joint tree with a cycle;
yourdfpy recovers from broken XML by guessing. So every URDF robosculpt reads goes through
:func:`check_urdf` first: a strict XML parse (well-formed, one root element, no undefined entity),
then the layout urdfdom needs, each mistake named by its link or joint and attribute:

* the root element is ``<robot>`` with a ``name``;
* links and joints have unique, non-empty names; every joint has a known ``type`` (revolute,
  continuous, prismatic, fixed, floating, planar) and ``<parent link>``/``<child link>`` naming
  links that exist;
* the joints form one tree: every link has at most one parent joint, exactly one link has none
  (the root), and every link is reached from it (no cycle);
* numbers are plain finite decimals (no ``nan``, ``inf``, commas or padding), vectors have 3 of
  them: origins, axes, limits (``effort`` and ``velocity`` required, not negative; ``lower <= upper``
  for revolute and prismatic joints, which need a ``<limit>``), dynamics, mimic, inertials
  (``mass`` and the six inertia terms), and the geometry of visuals and collisions.

:func:`quiet_native_stderr` and :func:`quiet_yourdfpy` are the safety net around the libraries'
own parsers: what they would still print is dropped, their exceptions carry the reason.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator

from ..errors import ModelError

__all__ = ["URDF_JOINT_TYPES", "check_urdf", "parse_xml", "quiet_native_stderr", "quiet_yourdfpy"]

#: The joint types of the URDF specification.
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: A number as urdfdom reads it: a plain decimal, optionally with an exponent.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NUMBER_TEXT = "a finite decimal number such as -1.5 or 2e-3"
#: Numeric attributes: (element, attribute names, required).
_JOINT_NUMBERS = (
    ("dynamics", ("damping", "friction"), False),
    ("mimic", ("multiplier", "offset"), False),
    ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"), False),
)
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: Geometry shapes: attribute -> number of values (1 a scalar, 3 a vector), required.
_SHAPES: dict[str, tuple[tuple[str, int, bool], ...]] = {
    "box": (("size", 3, True),),
    "cylinder": (("radius", 1, True), ("length", 1, True)),
    "capsule": (("radius", 1, True), ("length", 1, True)),
    "sphere": (("radius", 1, True),),
    "mesh": (("scale", 3, False),),
}


def _fail(source: str, where: str, message: str, value: object = None, expected: str | None = None) -> ModelError:
    return ModelError(message, field=f"{source}: {where}", value=value, expected=expected)


def _local(tag: object) -> str:
    """An element's tag without its XML namespace (``{uri}robot`` -> ``robot``)."""
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def parse_xml(text: str, source: str = "urdf") -> ET.Element:
    """The root element of ``text`` parsed strictly (expat): raise :class:`ModelError` naming the line and column."""
    try:
        return ET.fromstring(text.lstrip("\ufeff"))
    except ET.ParseError as exc:
        raise ModelError(f"not well-formed XML: {exc}", field=source) from None
    except (ValueError, LookupError) as exc:  # an encoding declaration Python does not know, NUL bytes
        raise ModelError(f"not well-formed XML: {exc}", field=source) from None


def _number(source: str, where: str, text: str | None, *, minimum: float | None = None) -> float:
    if text is None or not _NUMBER.fullmatch(text) or not math.isfinite(float(text)):
        raise _fail(source, where, "not a number", text, _NUMBER_TEXT)
    v = float(text)
    if minimum is not None and v < minimum:
        raise _fail(source, where, "must not be negative", text, f">= {minimum:g}")
    return v


def _vector(source: str, where: str, text: str, size: int = 3) -> list[float]:
    parts = text.split()
    if len(parts) != size:
        raise _fail(source, where, f"needs {size} numbers separated by spaces", text, f"{size} numbers such as '0 0 1'")
    return [_number(source, where, p) for p in parts]


def _attributes(source: str, where: str, el: ET.Element | None, names: tuple[str, ...], required: bool) -> None:
    if el is None:
        return
    for name in names:
        value = el.get(name)
        if value is None and not required:
            continue
        if value is None:
            raise _fail(source, f"{where} <{_local(el.tag)} {name}>", "missing attribute", expected=_NUMBER_TEXT)
        _number(source, f"{where} <{_local(el.tag)} {name}>", value)


def _origin(source: str, where: str, parent: ET.Element) -> None:
    origin = parent.find("origin")
    if origin is None:
        return
    for name in ("xyz", "rpy"):
        if origin.get(name) is not None:
            _vector(source, f"{where} <origin {name}>", origin.get(name, ""))


def _check_link(source: str, link: ET.Element, name: str) -> None:
    where = f"link {name!r}"
    inertial = link.find("inertial")
    if inertial is not None:
        _origin(source, f"{where} <inertial>", inertial)
        mass = inertial.find("mass")
        inertia = inertial.find("inertia")
        if mass is None or inertia is None:
            raise _fail(source, f"{where} <inertial>", "needs <mass value> and <inertia ixx .. izz>")
        _attributes(source, f"{where} <inertial>", mass, ("value",), True)
        _attributes(source, f"{where} <inertial>", inertia, _INERTIA, True)
    for kind in ("visual", "collision"):
        for item in link.findall(kind):
            _origin(source, f"{where} <{kind}>", item)
            geometry = item.find("geometry")
            shapes = [] if geometry is None else [s for s in geometry if _local(s.tag) in _SHAPES]
            if len(shapes) != 1:
                raise _fail(source, f"{where} <{kind}>", "needs a <geometry> of one shape", expected=", ".join(_SHAPES))
            shape = shapes[0]
            at = f"{where} <{kind}> <{_local(shape.tag)}"
            if _local(shape.tag) == "mesh" and not shape.get("filename"):
                raise _fail(source, f"{at} filename>", "missing attribute", expected="the mesh file")
            for attr, size, required in _SHAPES[_local(shape.tag)]:
                value = shape.get(attr)
                if value is None and required:
                    raise _fail(source, f"{at} {attr}>", "missing attribute", expected=_NUMBER_TEXT)
                if value is not None and size > 1:
                    _vector(source, f"{at} {attr}>", value, size)
                elif value is not None:
                    _number(source, f"{at} {attr}>", value, minimum=0)


def _check_joint(source: str, joint: ET.Element, name: str, links: set[str]) -> tuple[str, str]:
    """Check one joint's type, links and numbers; return its (parent, child) links."""
    where = f"joint {name!r}"
    kind = joint.get("type")
    if kind not in URDF_JOINT_TYPES:
        raise _fail(source, f"{where} type", "unknown joint type", kind, ", ".join(URDF_JOINT_TYPES))
    ends = []
    for end in ("parent", "child"):
        el = joint.find(end)
        link = None if el is None else el.get("link")
        if not link:
            raise _fail(source, f"{where} <{end} link>", f"the joint names no {end} link", expected=f'<{end} link="..."/>')
        if link not in links:
            raise _fail(source, f"{where} <{end} link>", "no such link", link, "a <link> of the URDF")
        ends.append(link)
    _origin(source, where, joint)
    axis = joint.find("axis")
    if axis is not None and kind not in ("fixed", "floating") and axis.get("xyz") is not None:
        _vector(source, f"{where} <axis xyz>", axis.get("xyz", ""))
    limit = joint.find("limit")
    if limit is None and kind in ("revolute", "prismatic"):
        raise _fail(
            source, where, f"a {kind} joint needs a <limit>", expected='<limit lower=".." upper=".." effort=".." velocity=".."/>'
        )
    if limit is not None:
        for attr in ("effort", "velocity"):
            _number(source, f"{where} <limit {attr}>", limit.get(attr), minimum=0)
        lower = _number(source, f"{where} <limit lower>", limit.get("lower", "0"))
        upper = _number(source, f"{where} <limit upper>", limit.get("upper", "0"))
        if kind in ("revolute", "prismatic") and lower > upper:
            raise _fail(source, f"{where} <limit lower>", "lower limit above upper limit", (lower, upper), "lower <= upper")
    for element, names, required in _JOINT_NUMBERS:
        _attributes(source, where, joint.find(element), names, required)
    return ends[0], ends[1]


def _named(source: str, elements: list[ET.Element], what: str) -> dict[str, ET.Element]:
    out: dict[str, ET.Element] = {}
    for k, el in enumerate(elements):
        name = el.get("name")
        if not name:
            raise _fail(source, f"{what} {k + 1}", f"a <{what}> without a name", expected=f'<{what} name="...">')
        if name in out:
            raise _fail(source, f"{what} {name!r}", f"duplicate {what} name", name, f"one <{what}> of each name")
        out[name] = el
    return out


def _check_tree(source: str, links: dict[str, ET.Element], edges: dict[str, tuple[str, str]]) -> None:
    """One root link, at most one parent joint per link, every link reached from the root."""
    parent_of: dict[str, str] = {}
    for joint, (_parent, child) in edges.items():
        if child in parent_of:
            raise _fail(
                source, f"link {child!r}", "has two parent joints", (parent_of[child], joint), "one joint ending at each link"
            )
        parent_of[child] = joint
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise _fail(
            source,
            "links",
            "the joints form a cycle: no root link" if not roots else "more than one root link (links no joint ends at)",
            roots[:5] if roots else None,
            "one root link, the others joined to it",
        )
    children: dict[str, list[str]] = {}
    for parent, child in edges.values():
        children.setdefault(parent, []).append(child)
    seen, todo = {roots[0]}, [roots[0]]
    while todo:
        for child in children.get(todo.pop(), ()):
            if child not in seen:
                seen.add(child)
                todo.append(child)
    lost = [name for name in links if name not in seen]
    if lost:
        raise _fail(source, f"link {lost[0]!r}", "the joints form a cycle: not reached from the root link", roots[0])


def check_urdf(text: str, source: str = "urdf") -> ET.Element:
    """Check a URDF's XML (module docstring); return its root element, or raise :class:`ModelError`.

    Args:
        text: The URDF.
        source: Where it came from (a path, ``<string>``), named in the message.
    """
    root = parse_xml(text, source)
    if _local(root.tag) != "robot":
        raise _fail(source, "root element", "not a URDF", f"<{_local(root.tag)}>", "<robot>")
    if root.get("name") is None:
        raise _fail(source, "<robot name>", "the robot has no name", expected='<robot name="...">')
    links = _named(source, [el for el in root if _local(el.tag) == "link"], "link")
    if not links:
        raise _fail(source, "<robot>", "the URDF has no <link>", expected="at least one link")
    joints = _named(source, [el for el in root if _local(el.tag) == "joint"], "joint")
    for name, link in links.items():
        _check_link(source, link, name)
    edges = {name: _check_joint(source, joint, name, set(links)) for name, joint in joints.items()}
    _check_tree(source, links, edges)
    return root


@contextlib.contextmanager
def quiet_native_stderr() -> Iterator[None]:
    """Send file descriptor 2 to the null device meanwhile (native libraries' prints), restoring it after."""
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (a daemon): nothing to silence
        yield
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
        finally:
            os.close(null)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


@contextlib.contextmanager
def quiet_yourdfpy() -> Iterator[None]:
    """yourdfpy's log records (unresolved mesh files, its recovering parser) dropped meanwhile."""
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)
