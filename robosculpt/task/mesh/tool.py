"""The milling tool of a mesh task (issue 14): a spherical burr on a cylindrical shaft, and how it cuts.

The ``[tool]`` table; lengths in m, speeds in m/s; ``max_engagement`` in mm^3/s (a bone burr's removal rates are
tens of mm^3/s), :attr:`Tool.max_engagement` in m^3/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

from ..._tables import Meta, Table, parse
from ..._validate import finite_number
from ...errors import InvalidInput

__all__ = ["Tool", "ToolTable", "tool_from_table", "TOOL_KEYS"]

#: Largest tool dimension (m) accepted: a burr for bone is millimetres.
MAX_TOOL_LENGTH = 0.5
#: Most finishing rings between two layers (each costs a layer's planning).
MAX_FINISH_RINGS = 8


@dataclass(frozen=True)
class Tool:
    """Attributes:
    burr_radius: r of the spherical burr (m).
    shaft_radius: of the shaft, a capsule from the burr's surface (m).
    shaft_length: how far the shaft reaches from the burr's centre (m).
    step_over: fraction of the burr's diameter between neighbouring passes (0 < . <= 1).
    layer_depth: between layers (m).
    finish_rings: finishing rings between two layers (and between the opening and the first), evenly spaced: each
        follows the burr region's outline at its height, so the cusps z-level layers leave on a sloped wall are
        those of layers ``finish_rings + 1`` times closer (issue 23). 0: none.
    feed_rate: along the path (m/s).
    accel_limit: tangential and normal acceleration bound of the time law (m/s^2).
    max_engagement: the most material removal rate (m^3/s) of the adaptive feed (issue 23, item 7), or None: the
        fixed feed. With it, the feed is slowed where the burr would remove more and is ``feed_rate`` at most.
    """

    burr_radius: float = 0.002
    shaft_radius: float = 0.001
    shaft_length: float = 0.03
    step_over: float = 0.5
    layer_depth: float = 0.001
    finish_rings: int = 1
    feed_rate: float = 0.003
    accel_limit: float = 0.05
    max_engagement: float | None = None

    def __post_init__(self) -> None:
        for key in ("burr_radius", "shaft_radius", "shaft_length", "layer_depth", "feed_rate", "accel_limit"):
            value = finite_number(getattr(self, key), f"tool.{key}", positive=True)
            if key != "accel_limit" and key != "feed_rate" and value > MAX_TOOL_LENGTH:
                raise InvalidInput("too large", field=f"tool.{key}", value=value, expected=f"at most {MAX_TOOL_LENGTH} m")
            object.__setattr__(self, key, value)
        step = finite_number(self.step_over, "tool.step_over", positive=True)
        if step > 1.0:
            raise InvalidInput("passes would leave ridges uncut", field="tool.step_over", value=step, expected="in (0, 1]")
        object.__setattr__(self, "step_over", step)
        rings = self.finish_rings
        if isinstance(rings, bool) or not isinstance(rings, int) or not 0 <= rings <= MAX_FINISH_RINGS:
            raise InvalidInput(
                "bad number of finishing rings",
                field="tool.finish_rings",
                value=rings,
                expected=f"an integer in [0, {MAX_FINISH_RINGS}]",
            )
        if self.max_engagement is not None:
            object.__setattr__(self, "max_engagement", finite_number(self.max_engagement, "tool.max_engagement", positive=True))
        if self.shaft_radius > self.burr_radius:
            raise InvalidInput(
                "the shaft is wider than the burr",
                field="tool.shaft_radius",
                value=self.shaft_radius,
                expected=f"<= burr_radius = {self.burr_radius}",
            )
        if self.layer_depth > 2.0 * self.burr_radius:
            raise InvalidInput(
                "layers farther apart than the burr's diameter leave material between them",
                field="tool.layer_depth",
                value=self.layer_depth,
                expected=f"<= {2 * self.burr_radius:g} m",
            )


class ToolTable(Table, frozen=True):
    """``[tool]`` of a mesh task: the spherical burr and the shaft, a capsule from the burr's surface; the rules
    joining two values (the shaft no wider than the burr, layers at most its diameter apart) are :class:`Tool`'s."""

    burr_radius: Annotated[float, Meta(gt=0, le=MAX_TOOL_LENGTH, description="r of the spherical burr (m)")] = Tool.burr_radius
    shaft_radius: Annotated[float, Meta(gt=0, le=MAX_TOOL_LENGTH, description="of the shaft, <= burr_radius (m)")] = (
        Tool.shaft_radius
    )
    shaft_length: Annotated[
        float, Meta(gt=0, le=MAX_TOOL_LENGTH, description="how far the shaft reaches from the burr's centre (m)")
    ] = Tool.shaft_length
    step_over: Annotated[float, Meta(gt=0, le=1, description="fraction of the burr's diameter between passes")] = Tool.step_over
    layer_depth: Annotated[
        float, Meta(gt=0, le=MAX_TOOL_LENGTH, description="between layers, at most the burr's diameter (m)")
    ] = Tool.layer_depth
    finish_rings: Annotated[
        int,
        Meta(
            ge=0,
            le=MAX_FINISH_RINGS,
            description="finishing rings along the wall between two layers, evenly spaced (0: none): they cut the cusps "
            "the layers leave on a sloped wall",
        ),
    ] = Tool.finish_rings
    feed_rate: Annotated[float, Meta(gt=0, description="along the path (m/s)")] = Tool.feed_rate
    accel_limit: Annotated[float, Meta(gt=0, description="the time law's tangential and normal bound (m/s^2)")] = Tool.accel_limit
    max_engagement: Annotated[
        Annotated[float, Meta(gt=0)] | None,
        Meta(
            description="the most material removal rate (mm^3/s): the feed slows where the cut simulation's engagement "
            "would exceed it, up to feed_rate where it is light (default: the fixed feed)"
        ),
    ] = None


#: Keys of the ``[tool]`` table.
TOOL_KEYS = set(ToolTable.__struct_fields__)


def tool_from_table(table: dict[str, Any]) -> Tool:
    """``[tool]``: every key checked, missing keys take the defaults."""
    t = parse(ToolTable, table, where="tool")
    values = {k: getattr(t, k) for k in t.__struct_fields__}
    if values["max_engagement"] is not None:
        values["max_engagement"] *= 1e-9  # mm^3/s -> m^3/s
    return Tool(**values)
