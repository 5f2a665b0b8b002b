"""The milling tool of a mesh task (issue 14): a spherical burr on a cylindrical shaft, and how it cuts.

The ``[tool]`` table; lengths in m, speeds in m/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .._validate import check_keys, finite_number
from ..errors import InvalidInput

__all__ = ["Tool", "tool_from_table", "TOOL_KEYS"]

TOOL_KEYS = {"burr_radius", "shaft_radius", "shaft_length", "step_over", "layer_depth", "feed_rate", "accel_limit"}
#: Largest tool dimension (m) accepted: a burr for bone is millimetres.
MAX_TOOL_LENGTH = 0.5


@dataclass(frozen=True)
class Tool:
    """Attributes:
    burr_radius: r of the spherical burr (m).
    shaft_radius: of the shaft, a capsule from the burr's surface (m).
    shaft_length: how far the shaft reaches from the burr's centre (m).
    step_over: fraction of the burr's diameter between neighbouring passes (0 < . <= 1).
    layer_depth: between layers (m).
    feed_rate: along the path (m/s).
    accel_limit: tangential and normal acceleration bound of the time law (m/s^2).
    """

    burr_radius: float = 0.002
    shaft_radius: float = 0.001
    shaft_length: float = 0.03
    step_over: float = 0.5
    layer_depth: float = 0.001
    feed_rate: float = 0.003
    accel_limit: float = 0.05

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


def tool_from_table(table: dict[str, Any]) -> Tool:
    """``[tool]``: every key checked, missing keys take the defaults."""
    check_keys(table, TOOL_KEYS, "tool")
    return Tool(**{k: finite_number(v, f"tool.{k}") for k, v in table.items()})
