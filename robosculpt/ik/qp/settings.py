"""The constrained formulation: each step a small dense QP in the joint rates (beside the thesis's (5.39)).

Variables x = (qdot, alpha), alpha in [0, 1] the path-speed scaling (as Drake's differential IK).
Objective, with the task rows A qdot = alpha ff + fb of :mod:`robosculpt.ik.qp.terms` (the closed-loop
law (5.35)-(5.38) of the chosen rows)::

    |A qdot - alpha ff - fb|^2                          track the path (weight 1)
    + w_q (qdot_7 - alpha q7dot_d - K_q e_q)^2          only with clearance = "equality" (4.20)
    + w_post |qdot - k_post (q_ref - q)|^2              posture: resolves the redundancy
    + w_alpha (alpha - 1)^2                             full speed unless a constraint forbids it

subject to the limits and constraints of :mod:`robosculpt.ik.qp.constraints` (joint velocity and
position limits, locked joints, the clearance sphere as an inequality, collision dampers). The
weights make slowing down cheaper than leaving the path (w_alpha = 1e-6 against the task rows'
weight 1, whose feed-forward is some 1e-2 m/s), and the posture term weaker still (w_post = 1e-10),
so that it never slows the path. The q7 set-point row is weaker than the path too (w_q = 1e-4): with
``rows = "full"`` the pose and the set-point take all seven joints, and where a damper binds (the thesis's
own solution passes 2.9 mm inside the head on Task 1) one of them must give way; with w_q = 1 the two
shared the violation, the path's share slowed the path and alpha fell to 0 ("stuck", Task 2 at 2.15 s
of path time at any rate), with w_q = 1e-4 the set-point gives way and the path keeps its speed (its
residual some w_q times the violation, below :data:`~robosculpt.ik.qp.step.ON_PATH`; where no constraint
binds, the posture term then moves q7 off q7_d by some w_post / w_q of its pull, ~3e-6 m on Task 1).
The step integrates
q_{k+1} = q_k + qdot dt and the path time tau_{k+1} = tau_k + alpha dt; the run ends when tau
reaches the task's end. It stops as "stuck" when alpha stays below 1 % for ``stuck_after`` s,
and as "infeasible" when the QP has no solution (with the active constraints and the partial result).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from ..._validate import finite_number
from ...errors import InvalidInput
from ...model.robot import Robot
from ..table import CLEARANCES, DEFAULT_IK, FORMULATIONS, ROWS, IKTable, read_ik

__all__ = ["ConstrainedSettings", "CLEARANCES", "FORMULATIONS", "ROWS", "parse_locks", "check_formulation"]

_D = DEFAULT_IK  # the defaults are the [ik] table's (robosculpt.ik.table)


@dataclass(frozen=True)
class ConstrainedSettings:
    """The constrained step's settings (units: m, rad, s).

    Attributes:
        rows: ``full`` | ``axis`` | ``position`` (:mod:`robosculpt.ik.qp.terms`).
        clearance: ``equality`` (the thesis's q7 set-point row), ``inequality`` (frame 6 outside s_cl) or ``off``.
        collisions: add the collision dampers (arm-head, arm-table, self).
        influence: distance (m) below which a pair gets a damper.
        damper_gain: gamma dt of every damper (0 < gain <= 1): the share of the distance to the bound
            a step may close.
        recovery_speed: largest separation speed (m/s) asked of a pair inside the margin.
        limit_margin: joint-limit margin (rad or m) and limit_gain its damper gain.
        max_speed, max_prismatic_speed: joint speed bounds (rad/s; m/s for prismatic joints) besides the URDF's.
        posture_weight, posture_gain: w_post and k_post (1/s) of the posture term.
        speed_weight: w_alpha.
        prismatic_weight: w_q of the equality clearance row.
        stuck_after: s with alpha < 1 % before the run stops as stuck.
        locked: joint name -> value (None: held at q0), removed from the motion (thesis 7.2).

    Each but ``locked`` is a key of the task file's ``[ik]`` table (:class:`~robosculpt.ik.table.IKTable`, which
    declares its default and range; ``locked`` is its ``lock``).
    """

    rows: str = _D.rows
    clearance: str = _D.clearance
    collisions: bool = _D.collisions
    influence: float = _D.influence
    damper_gain: float = _D.damper_gain
    recovery_speed: float = _D.recovery_speed
    limit_margin: float = _D.limit_margin
    limit_gain: float = _D.limit_gain
    max_speed: float = _D.max_speed
    max_prismatic_speed: float = _D.max_prismatic_speed
    posture_weight: float = _D.posture_weight
    posture_gain: float = _D.posture_gain
    speed_weight: float = _D.speed_weight
    prismatic_weight: float = _D.prismatic_weight
    stuck_after: float = _D.stuck_after
    locked: dict[str, float | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        read_ik({k: _plain(getattr(self, k)) for k in self.keys()}, where="")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The settings that are ``[ik]`` keys (all but ``locked``, which is ``lock``)."""
        return tuple(f.name for f in fields(cls) if f.name != "locked")

    @classmethod
    def from_table(cls, ik: Mapping[str, Any] | IKTable, **overrides: Any) -> ConstrainedSettings:
        """From a task file's ``[ik]`` table (raw, then parsed by :func:`~robosculpt.ik.table.read_ik`, or parsed)
        and overrides (None: unset; ``lock`` as a list of ``NAME`` or ``NAME=VALUE``)."""
        table = read_ik(ik)
        keys = cls.keys()
        values: dict[str, Any] = {k: getattr(table, k) for k in keys}
        values.update({k: v for k, v in overrides.items() if v is not None and k in keys})
        lock = overrides.get("lock") if overrides.get("lock") is not None else table.lock
        return cls(**values, locked=parse_locks(lock))

    def summary(self) -> dict[str, Any]:
        """The settings as JSON (a report's ``formulation``)."""
        out: dict[str, Any] = {k: getattr(self, k) for k in self.keys()}
        out["locked"] = dict(self.locked)
        return out

    def freed(self) -> list[str]:
        """The degrees of freedom the settings free, which are then not errors: ``orientation about the tool
        axis`` (rows axis), ``orientation`` (rows position), ``prismatic set-point`` (clearance not equality)."""
        out = {"axis": ["orientation about the tool axis"], "position": ["orientation"]}.get(self.rows, [])
        return out + (["prismatic set-point"] if self.clearance != "equality" else [])

    def stuck_hint(self, active: tuple[str, ...] | list[str]) -> str:
        """What to change when the path stopped with the limits or constraints ``active`` bounding it (names of
        :data:`~robosculpt.ik.qp.constraints.ACTIVE_BITS`): the ``[ik]`` keys that free the motion they block."""
        hints = []
        if {"arm_head", "arm_table", "self"} & set(active):
            if self.clearance == "equality" and self.prismatic_weight > DEFAULT_IK.prismatic_weight:
                hints.append(
                    f"the q7 set-point (prismatic_weight = {self.prismatic_weight:g}) holds the freedom the dampers need: "
                    f'lower prismatic_weight (default {DEFAULT_IK.prismatic_weight:g}) or set clearance = "inequality"'
                )
            else:
                hints.append('free a degree of freedom (rows = "axis", clearance = "inequality") or place the task farther away')
        if "joint_velocity" in active:
            hints.append("raise max_speed / max_prismatic_speed")
        if "joint_position" in active or self.locked:
            hints.append("a joint limit or lock bounds the path: unlock joints or place the task elsewhere")
        return "; ".join(hints)

    def with_locks(self, locked: dict[str, float | None]) -> ConstrainedSettings:
        return replace(self, locked=dict(locked))

    def speed_bounds(self, robot: Robot) -> np.ndarray:
        """The joint speed bound of each joint (rad/s or m/s)."""
        return np.where(robot.is_prismatic, self.max_prismatic_speed, self.max_speed)

    def locked_mask(self, robot: Robot) -> np.ndarray:
        """Which joints are locked; unknown names are refused."""
        mask = np.zeros(robot.nq, dtype=bool)
        for name in self.locked:
            if name not in robot.joint_names:
                raise InvalidInput("no such joint to lock", field="lock", value=name, expected=", ".join(robot.joint_names))
            mask[robot.joint_names.index(name)] = True
        return mask


def parse_locks(items: object) -> dict[str, float | None]:
    """``["joint1", "joint2=0.6"]`` -> {joint1: None (held at q0), joint2: 0.6} (rad or m)."""
    if isinstance(items, str) or not isinstance(items, (list, tuple)):
        raise InvalidInput("must be a list of joint names (NAME or NAME=VALUE)", field="lock", value=items)
    out: dict[str, float | None] = {}
    for item in items:
        if not isinstance(item, str) or not item:
            raise InvalidInput("must be NAME or NAME=VALUE", field="lock", value=item)
        name, _, value = item.partition("=")
        try:
            out[name] = float(value) if value else None
        except ValueError:
            raise InvalidInput("the value of a locked joint must be a number", field="lock", value=item) from None
        if out[name] is not None:
            finite_number(out[name], f"lock {name}")
    return out


def check_formulation(formulation: str) -> str:
    """Return ``formulation`` if it is one of :data:`FORMULATIONS`, else raise."""
    if formulation not in FORMULATIONS:
        raise InvalidInput("unknown formulation", field="formulation", value=formulation, expected=" | ".join(FORMULATIONS))
    return formulation


def _plain(value: object) -> object:
    """A numpy scalar as the Python number it holds (the table's types are Python's)."""
    return value.item() if isinstance(value, np.generic) else value
