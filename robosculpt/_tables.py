"""Typed tables: a TOML or JSON table is parsed into a frozen :class:`Table`, then built (issue 22).

Each input table (the task file's sections, ``[ik]``, ``[patient]``, the DH table, the study file) is declared
once as a :class:`Table` subclass in the subpackage that gives its keys their meaning. :func:`parse` checks
types, ranges and unknown keys with msgspec and maps its error onto the package's one-line message (field,
value, expected); rules that join several fields stay as code in the builder. :func:`key_rows` renders a
table's keys for ``docs/FORMATS.md``, so that the documentation is generated from the declaration.

msgspec was chosen over pydantic and attrs+cattrs by measurement (``scripts/bench_tables.py``, the default DH
table): it validates it about 5 times faster than pydantic and 12 times faster than cattrs (9 us here),
it imports faster than either, its error names the key path and the type
expected in one line (pydantic's spans several; cattrs by default turns the string "0.07" into a number), and
viser already depends on it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping
from typing import Any, TypeVar

import msgspec

from ._validate import shown_value
from .errors import InvalidInput

__all__ = ["Table", "parse", "key_rows", "key_table", "Meta"]

Meta = msgspec.Meta
T = TypeVar("T")


class Table(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Base of every typed input table: immutable, and an unknown key is refused by name.

    Subclass it as ``class Cavity(Table, frozen=True):`` (msgspec inherits the setting; mypy wants it said).
    """


_AT = re.compile(r" - at `\$(?P<path>[^`]*)`$")
_STEP = re.compile(r"\.([^.\[]+)|\[(\d+)\]")
_WORDS = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false",
    "str": "a string",
    "array": "a list",
    "object": "a table",
    "null": "nothing",
}


def parse(kind: type[T], raw: object, *, where: str) -> T:
    """``raw`` (a mapping read from TOML or JSON) as a ``kind``, or :class:`InvalidInput` naming the key.

    Args:
        kind: A :class:`Table` subclass (or any type msgspec converts to).
        raw: The table as read: nested dicts, lists, numbers and strings.
        where: The table's name in the file (``"ik"``, ``"cavity"``), prefixed to every field named.

    Raises:
        InvalidInput: a key is unknown or missing, a value has the wrong type or range, or a number is
            not finite (``nan`` and ``inf`` are TOML numbers; no table accepts them).
    """
    try:
        table = msgspec.convert(raw, kind, strict=True)
    except msgspec.ValidationError as exc:
        raise _invalid(str(exc), raw, where, kind) from None
    for field, value in _floats(table, where):
        if not math.isfinite(value):
            raise InvalidInput("must be finite", field=field, value=value)
    return table


def _invalid(text: str, raw: object, where: str, kind: object = None) -> InvalidInput:
    at = _AT.search(text)
    steps = [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _STEP.finditer(at["path"])] if at else []
    message = text[: at.start()] if at else text
    field = _join(where, steps)
    unknown = re.fullmatch(r"Object contains unknown field `(.+)`", message)
    if unknown:
        return InvalidInput("unknown key", field=_join(where, [*steps, unknown[1]]), expected=_keys(kind, steps))
    missing = re.fullmatch(r"Object missing required field `(.+)`", message)
    if missing:
        return InvalidInput("missing key", field=_join(where, [*steps, missing[1]]))
    value = shown_value(_lookup(raw, steps))
    sized = re.fullmatch(r"Expected `array` of length (\d+), got (\d+)", message)
    if sized:
        return InvalidInput(f"{sized[2]} values", field=field, value=value, expected=f"a list of {sized[1]}")
    typed = re.fullmatch(r"Expected `([\w |]+)`, got `(\w+)`", message)
    if typed:
        kinds = [w for w in typed[1].split(" | ") if w != "null"] or ["null"]  # an optional key: what it takes when given
        words = " or ".join(_WORDS.get(w, w) for w in kinds)
        return InvalidInput(f"must be {words}", field=field, value=value, expected=_choices(kind, steps))
    ranged = re.fullmatch(r"Expected `(\w+)` (.+)", message)
    if ranged:
        return InvalidInput("out of range", field=field, value=value, expected=ranged[2])
    choice = re.fullmatch(r"Invalid enum value .+", message)
    if choice:
        return InvalidInput("not one of the accepted values", field=field, value=value, expected=_choices(kind, steps))
    tag = re.fullmatch(r"Invalid value .+", message)
    if tag and _choices(kind, steps):  # a tagged union's tag
        return InvalidInput("not one of the accepted kinds", field=field, value=value, expected=_choices(kind, steps))
    return InvalidInput(message[:1].lower() + message[1:], field=field, value=value)


def _nodes(kind: Any, steps: list[str | int]) -> list[msgspec.inspect.Type]:
    """The types at ``steps`` (keys and list indices) of ``kind``, unions and metadata unwrapped."""
    if kind is None:
        return []

    def flat(nodes: list[msgspec.inspect.Type]) -> list[msgspec.inspect.Type]:
        out: list[msgspec.inspect.Type] = []
        while nodes:
            node = nodes.pop(0)
            node = node.type if isinstance(node, msgspec.inspect.Metadata) else node
            if isinstance(node, msgspec.inspect.UnionType):
                nodes.extend(node.types)
            else:
                out.append(node)
        return out

    nodes = flat([msgspec.inspect.type_info(kind)])
    for step in steps:
        found: list[msgspec.inspect.Type] = []
        for node in nodes:
            if isinstance(node, msgspec.inspect.StructType) and isinstance(step, str):
                if node.tag_field == step:
                    found.append(msgspec.inspect.LiteralType((node.tag,)))
                found.extend(f.type for f in node.fields if f.encode_name == step)
            elif isinstance(step, int) and isinstance(node, (msgspec.inspect.ListType, msgspec.inspect.VarTupleType)):
                found.append(node.item_type)
        nodes = flat(found)
    return nodes


def _listed(items: list[str]) -> str | None:
    return None if not items else items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _choices(kind: Any, steps: list[str | int]) -> str | None:
    """The accepted values at ``steps`` of ``kind``: a ``Literal``'s values or a tagged union's tags ("a, b or c")."""
    values = [v for n in _nodes(kind, steps) if isinstance(n, msgspec.inspect.LiteralType) for v in n.values]
    return _listed([f'"{v}"' if isinstance(v, str) else str(v) for v in values])


def _keys(kind: Any, steps: list[str | int]) -> str | None:
    """The keys of the table at ``steps`` of ``kind`` ("one of a, b, c")."""
    names = [f.encode_name for n in _nodes(kind, steps) if isinstance(n, msgspec.inspect.StructType) for f in n.fields]
    return "one of " + ", ".join(dict.fromkeys(names)) if names else None


def _join(where: str, steps: list[str | int]) -> str:
    text = where
    for step in steps:
        text = f"{text}[{step}]" if isinstance(step, int) else (f"{text}.{step}" if text else step)
    return text


def _lookup(raw: object, steps: list[str | int]) -> object:
    for step in steps:
        if isinstance(raw, Mapping) and step in raw:
            raw = raw[step]
        elif isinstance(raw, (list, tuple)) and isinstance(step, int) and step < len(raw):
            raw = raw[step]
        else:
            return None
    return raw


def _floats(value: object, field: str) -> Iterator[tuple[str, float]]:
    """Every float in a parsed table, with its field name (a stack: nesting depth is the user's)."""
    todo: list[tuple[str, Any]] = [(field, value)]
    while todo:
        name, item = todo.pop()
        if isinstance(item, float):
            yield name, item
        elif isinstance(item, msgspec.Struct):
            todo.extend((_join(name, [key]), getattr(item, key)) for key in item.__struct_fields__)
        elif isinstance(item, (list, tuple)):
            todo.extend((_join(name, [i]), x) for i, x in enumerate(item))
        elif isinstance(item, Mapping):
            todo.extend((_join(name, [str(k)]), x) for k, x in item.items())


def key_rows(kind: type[msgspec.Struct]) -> list[tuple[str, str, str, str]]:
    """The keys of a table for the documentation: (key, type, default, meaning) in declaration order.

    The meaning is the field's ``Meta(description=...)``; the type is msgspec's, with its bounds.
    """
    info = msgspec.inspect.type_info(kind)
    assert isinstance(info, msgspec.inspect.StructType)
    rows = []
    for f in info.fields:
        node, description = f.type, ""
        if isinstance(node, msgspec.inspect.Metadata):
            description = str((node.extra_json_schema or {}).get("description", ""))
            node = node.type
        default = "required" if f.required else _default(f)
        rows.append((f.encode_name, _type_name(node), default, description))
    return rows


def _default(f: msgspec.inspect.Field) -> str:
    if isinstance(f.default, msgspec.Struct):
        return "its own defaults"
    if f.default is None:
        return "left out"
    if isinstance(f.default, tuple):
        return repr(list(f.default))
    if f.default is not msgspec.NODEFAULT:
        return repr(f.default).replace("'", '"') if not isinstance(f.default, bool) else str(f.default).lower()
    if f.default_factory is msgspec.NODEFAULT:
        return ""
    value = f.default_factory()
    return "its keys' defaults" if isinstance(value, msgspec.Struct) else repr(value)


def _type_name(node: msgspec.inspect.Type) -> str:
    names = {
        msgspec.inspect.FloatType: "number",
        msgspec.inspect.IntType: "integer",
        msgspec.inspect.BoolType: "boolean",
        msgspec.inspect.StrType: "string",
    }
    base = names.get(type(node))
    if base is not None:
        bounds = [f"{op} {getattr(node, key)}" for key, op in _BOUNDS if getattr(node, key, None) is not None]
        return f"{base} ({', '.join(bounds)})" if bounds else base
    if isinstance(node, msgspec.inspect.LiteralType):
        return " or ".join(f'"{v}"' if isinstance(v, str) else str(v) for v in node.values)
    if isinstance(node, msgspec.inspect.TupleType) and len({repr(t) for t in node.item_types}) == 1:
        return f"list of {len(node.item_types)} {_type_name(node.item_types[0])}"
    if isinstance(node, (msgspec.inspect.ListType, msgspec.inspect.TupleType, msgspec.inspect.VarTupleType)):
        item = getattr(node, "item_type", None)
        return f"list of {_type_name(item)}" if item is not None else "list"
    if isinstance(node, msgspec.inspect.UnionType):
        return " or ".join(_type_name(t) for t in node.types if not isinstance(t, msgspec.inspect.NoneType))
    if isinstance(node, (msgspec.inspect.StructType, msgspec.inspect.DictType)):
        return "table"
    if isinstance(node, msgspec.inspect.Metadata):
        return _type_name(node.type)
    return type(node).__name__.removesuffix("Type").lower()


_BOUNDS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))


def key_table(kind: type[msgspec.Struct]) -> str:
    """:func:`key_rows` as a Markdown table (the text between a ``<!-- keys: NAME -->`` marker pair of FORMATS)."""
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    lines += [f"| `{key}` | {kind_} | {default} | {meaning} |" for key, kind_, default, meaning in key_rows(kind)]
    return "\n".join(lines)
