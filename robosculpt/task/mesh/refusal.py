"""Why a cavity is refused (issue 23): nothing of it can be milled, and where the burr did not fit.

The planner refuses a cavity only when no layer holds a place the tool reaches safely; the message names the
cause (the burr does not fit, a critical structure's margin, the shaft, the rim, no move) and, for the burr, the
section within its reach that holds the least of the ball's slice.
"""

from __future__ import annotations

import numpy as np

from ...errors import InvalidInput
from .cavity import MeshCavity
from .tool import Tool

__all__ = ["refuse_nothing", "misfit"]


def refuse_nothing(
    cavity: MeshCavity, radius: float, tool: Tool, first: dict[str, float], tolerance: float, *, erode_steps: int
) -> None:
    """Refuse a cavity of which nothing can be milled, naming why (and, when the burr does not fit, where)."""
    why = max(first, key=lambda k: first[k]) if first else "burr"
    if why == "burr":
        message, name, value, expected = misfit(cavity, -tool.layer_depth, radius, tolerance, erode_steps=erode_steps)
        raise InvalidInput(message, field=name, value=value, expected=expected, index=1)
    fields = {"critical": "critical.margin", "shaft": "tool.shaft_radius", "rim": "cavity.access", "access": "cavity.access"}
    reasons = {
        "critical": "every burr position keeps within a critical structure's margin",
        "shaft": "no tool axis within the inclination bound keeps the shaft off the bone",
        "rim": "no tool axis within the inclination bound passes through the opening",
        "access": "no move reaches the layer",
    }
    raise InvalidInput(
        f"nothing can be milled: in the first layer (depth {tool.layer_depth * 1e3:.3g} mm) {reasons[why]}",
        field=fields[why],
        expected="a cavity of which some part can be reached safely",
        index=1,
    )


def misfit(
    cavity: MeshCavity, height: float, radius: float, tolerance: float, *, erode_steps: int
) -> tuple[str, str, float, str]:
    """What did not fit where (message, field, value, expected): the first layer at local ``height`` (m), and the
    section within the burr's reach that holds the least of the ball's slice there (the widest circle it holds
    against the slice's diameter)."""
    import shapely

    where = f"the burr (radius {radius * 1e3:.3g} mm) does not fit the cavity's first layer at depth {-height * 1e3:.3g} mm"
    narrower = "a burr narrower than the cavity's sections"
    if -height >= cavity.depth:
        deep = f"a layer depth under the cavity's depth, {cavity.depth:.3g} m"
        return f"{where}: the cavity is only {cavity.depth * 1e3:.3g} mm deep", "tool.layer_depth", -height, deep
    top = -cavity.top_offset
    offsets = [float(dz) for dz in np.linspace(-radius, radius, erode_steps) if height + dz < top]
    if height + radius >= top:
        offsets.append(top - height)
    worst: tuple[float, float, float, float] | None = None  # (shortfall, depth, widest, needed), m
    for dz in offsets:
        section = cavity.section(round(height + dz, 12))
        need = 2.0 * (np.sqrt(max(radius * radius - dz * dz, 0.0)) + tolerance)
        wide = 0.0 if section.is_empty else 2.0 * float(shapely.maximum_inscribed_circle(section, 1e-6).length)
        if worst is None or need - wide > worst[0]:
            worst = (need - wide, -(height + dz), wide, need)
    assert worst is not None
    short, depth, wide, need = worst
    if short <= 0.0:
        text = "each section within the burr's reach holds its slice of the ball, but not at one place (the wall leans there)"
    elif wide == 0.0:
        text = f"the burr's ball reaches depth {depth * 1e3:.3g} mm, below the cavity's bottom ({cavity.depth * 1e3:.3g} mm)"
    else:
        text = (
            f"the section at depth {depth * 1e3:.3g} mm holds a circle {wide * 1e3:.3g} mm across at most, "
            f"the burr's ball is {need * 1e3:.3g} mm across there (its diameter {2e3 * radius:.3g} mm)"
        )
    return f"{where}: {text}", "tool.burr_radius", radius, narrower
