"""The typed tables' parse step: msgspec's errors become the package's one-line message (field, value, expected)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

import pytest

from robosculpt._tables import Meta, Table, key_rows, key_table, parse
from robosculpt.errors import InvalidInput


class Inner(Table, frozen=True):
    radius: Annotated[float, Meta(gt=0, description="radius (m)")]
    points: list[float] = []
    shape: Annotated[Literal["ball", "disc"], Meta(description="its shape")] | None = None
    guess: list[float] | None = None


class Outer(Table, frozen=True):
    kind: Literal["cone", "mesh"] = "cone"
    count: Annotated[int, Meta(ge=1, le=10)] = 3
    inner: Inner | None = None
    on: bool = False


@pytest.mark.parametrize(
    ("raw", "text"),
    [
        ({"count": "3"}, "sec.count: must be an integer (got '3')"),
        ({"count": True}, "sec.count: must be an integer (got True)"),
        ({"count": 11}, "sec.count: out of range (got 11, expected <= 10)"),
        ({"kind": "ball"}, 'sec.kind: not one of the accepted values (got \'ball\', expected "cone" or "mesh")'),
        (
            {"inner": {"radius": 1.0, "shape": "cube"}},
            'sec.inner.shape: not one of the accepted values (got \'cube\', expected "ball" or "disc")',
        ),
        ({"inner": {"radius": 1.0, "guess": "x"}}, "sec.inner.guess: must be a list (got 'x')"),
        ({"colour": 1}, "sec.colour: unknown key (expected one of kind, count, inner, on)"),
        ({"inner": {}}, "sec.inner.radius: missing key"),
        ({"inner": {"radius": -1.0}}, "sec.inner.radius: out of range (got -1.0, expected > 0.0)"),
        ({"inner": {"radius": math.nan}}, "sec.inner.radius: out of range (got nan, expected > 0.0)"),
        ({"inner": {"radius": 1.0, "points": [1.0, "a"]}}, "sec.inner.points[1]: must be a number (got 'a')"),
        ({"inner": {"radius": 1.0, "points": [1.0, math.inf]}}, "sec.inner.points[1]: must be finite (got inf)"),
        ({"on": "yes"}, "sec.on: must be true or false (got 'yes')"),
        ({"inner": {"radius": 1.0, "points": "x" * 100}}, "sec.inner.points: must be a list (got '<str>')"),
    ],
)
def test_errors_name_field_value_and_expected(raw, text):
    with pytest.raises(InvalidInput) as info:
        parse(Outer, raw, where="sec")
    assert str(info.value) == text
    assert isinstance(info.value, ValueError)


def test_parse_builds_frozen_tables_with_defaults():
    table = parse(Outer, {"inner": {"radius": 2}}, where="sec")
    assert table == Outer(kind="cone", count=3, inner=Inner(radius=2.0, points=[]), on=False)
    assert isinstance(table.inner.radius, float)  # an integer of TOML becomes a float where a number is declared
    with pytest.raises(AttributeError):
        table.count = 4  # type: ignore[misc]


def test_key_rows_document_type_bounds_default_and_meaning():
    assert key_rows(Inner)[:2] == [("radius", "number (> 0)", "required", "radius (m)"), ("points", "list of number", "[]", "")]
    rows = dict((k, (t, d)) for k, t, d, _ in key_rows(Outer))
    assert rows == {
        "kind": ('"cone" or "mesh"', '"cone"'),
        "count": ("integer (>= 1, <= 10)", "3"),
        "inner": ("table", "left out"),
        "on": ("boolean", "false"),
    }
    assert key_table(Inner).splitlines()[2] == "| `radius` | number (> 0) | required | radius (m) |"


def test_a_tagged_unions_unknown_kind_names_the_kinds_and_an_optional_keys_type_is_read() -> None:
    """A tagged union's tag (``kind``) out of its classes lists their tags; ``float | None`` is "a number"."""

    class Shape(Table, tag_field="kind", frozen=True):
        size: float | None = None

    class Ball(Shape, tag="ball", frozen=True):
        pass

    class Box(Shape, tag="box", frozen=True):
        pass

    with pytest.raises(InvalidInput) as err:
        parse(Ball | Box, {"kind": "cone"}, where="shape")
    assert str(err.value) == 'shape.kind: not one of the accepted kinds (got \'cone\', expected "ball" or "box")'
    with pytest.raises(InvalidInput) as err:
        parse(Ball | Box, {"kind": "box", "size": "big"}, where="shape")
    assert str(err.value) == "shape.size: must be a number (got 'big')"
