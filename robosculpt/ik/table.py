"""A task file's ``[ik]`` table, declared once: every key the IK's settings take, its type, range, default, meaning.

:class:`IKTable` is parsed (:func:`read_ik`) where a run is built from a task specification
(:func:`~robosculpt.ik.run_spec`, :func:`~robosculpt.ik.gains_from_task`,
:meth:`~robosculpt.ik.ConstrainedSettings.from_table`); the task layer carries the raw table and gives
it no meaning. The defaults here are the defaults of :class:`~robosculpt.ik.ConstrainedSettings`, whose
ranges are checked by this declaration too. Rules that need the robot (``initial_guess``'s length, the
joints named by ``lock``) are checked where the robot is known. ``docs/FORMATS.md``'s ``[ik]`` key table
is generated from this class (``scripts/gen_formats.py``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Literal, get_args

from .._tables import Meta, Table, parse

__all__ = ["IKTable", "IK_KEYS", "DEFAULT_IK", "read_ik", "FORMULATIONS", "INTEGRATORS", "ROWS", "CLEARANCES"]

Formulation = Literal["augmented", "constrained"]
Integrator = Literal["thesis", "accurate"]
RowsKind = Literal["full", "axis", "position"]
ClearanceRow = Literal["equality", "inequality", "off"]
#: ``augmented``: the thesis's J_aug (5.39); ``constrained``: a QP a step (:mod:`robosculpt.ik.qp`).
FORMULATIONS: tuple[str, ...] = get_args(Formulation)
#: ``thesis``: forward Euler (5.39); ``accurate``: RK4 on (5.38) with the exact rates.
INTEGRATORS: tuple[str, ...] = get_args(Integrator)
#: The task rows of :mod:`robosculpt.ik.qp.terms`: the pose, the pose but the spin about the tool axis, the position.
ROWS: tuple[str, ...] = get_args(RowsKind)
#: The clearance row: the q7 set-point of (4.20), frame 6 outside s_cl (4.21), or none.
CLEARANCES: tuple[str, ...] = get_args(ClearanceRow)

_Gain = Annotated[float, Meta(ge=0)]
#: A gain diagonal: one number K (K I) or three. (A list, not a tuple: msgspec 0.23's ``inspect.type_info``
#: crashes the interpreter at the next garbage collection on a union of a constrained float and a tuple.)
_Diagonal = _Gain | Annotated[list[_Gain], Meta(min_length=3, max_length=3)]


class IKTable(Table, frozen=True):
    """The ``[ik]`` table (units: m, rad, s); the constrained formulation's keys only matter with it."""

    gain_position: Annotated[_Diagonal, Meta(description="K_p of (5.36): a number (K_p I) or 3 numbers (1/s)")] = 1.0
    gain_orientation: Annotated[_Diagonal, Meta(description="K_o of (5.36): a number (K_o I) or 3 numbers (1/s)")] = 1.0
    gain_prismatic: Annotated[float, Meta(ge=0, description="K_q of (5.37), the prismatic set-point's gain (1/s)")] = 1.0
    integrator: Annotated[
        Integrator,
        Meta(
            description="`thesis`: forward Euler (5.39); `accurate`: RK4 on (5.38) with the exact rates "
            "(the augmented formulation only: refused with `constrained`, whose step is Euler on the QP's rate)"
        ),
    ] = "thesis"
    initial_guess: Annotated[
        list[float] | None,
        Meta(description="the first guess of the initial configuration (section 5.3), one value a joint (rad, m); default q_mid"),
    ] = None
    formulation: Annotated[
        Formulation,
        Meta(description="`augmented`: the thesis's J_aug, (5.39); `constrained`: a QP a step (limits, clearance, collisions)"),
    ] = "augmented"
    rows: Annotated[
        RowsKind,
        Meta(description="constrained: the task rows: the pose, the position and tool axis (the burr's spin free), the position"),
    ] = "full"
    clearance: Annotated[
        ClearanceRow,
        Meta(description="constrained: the q7 set-point row of (4.20), frame 6 kept outside s_cl (4.21), or none"),
    ] = "equality"
    collisions: Annotated[bool, Meta(description="constrained: dampers on the arm-head, arm-table and self pairs")] = True
    influence: Annotated[float, Meta(gt=0, description="constrained: distance below which a pair gets a damper (m)")] = 0.03
    damper_gain: Annotated[
        float, Meta(gt=0, le=1, description="constrained: gamma dt, the share of the distance to a bound one step may close")
    ] = 0.02
    recovery_speed: Annotated[
        float, Meta(gt=0, description="constrained: largest separation speed asked of a pair inside the margin (m/s)")
    ] = 0.02
    limit_margin: Annotated[float, Meta(ge=0, description="constrained: joint-limit margin (rad; m for a prismatic joint)")] = (
        0.01
    )
    limit_gain: Annotated[
        float, Meta(gt=0, le=1, description="constrained: the joint-limit damper's gain, a share of the distance per step")
    ] = 0.5
    max_speed: Annotated[float, Meta(gt=0, description="constrained: revolute joint speed bound, besides the URDF's (rad/s)")] = (
        2.0
    )
    max_prismatic_speed: Annotated[
        float, Meta(gt=0, description="constrained: prismatic joint speed bound, besides the URDF's (m/s)")
    ] = 0.2
    posture_weight: Annotated[
        float, Meta(gt=0, description="constrained: w_post, the posture term's weight (resolves the redundancy)")
    ] = 1e-10
    posture_gain: Annotated[float, Meta(ge=0, description="constrained: k_post, the posture term's gain to q_ref (1/s)")] = 1.0
    speed_weight: Annotated[
        float, Meta(gt=0, description="constrained: w_alpha, the cost of slowing the path below full speed")
    ] = 1e-6
    prismatic_weight: Annotated[
        float,
        Meta(ge=0, description="constrained: w_q, the equality clearance row's weight (below the path's 1: it gives way first)"),
    ] = 1e-4
    stuck_after: Annotated[
        float, Meta(ge=0, description="constrained: time with the path's speed below 1 % before the run stops as stuck (s)")
    ] = 0.5
    lock: Annotated[
        list[str],
        Meta(description='constrained: joints held at q0 (`"joint1"`) or at a value (`"joint2=0.6"`, rad or m), thesis 7.2'),
    ] = []


#: The keys of ``[ik]`` (a study's ``[task]`` takes them too).
IK_KEYS = frozenset(IKTable.__struct_fields__)
#: The table with every default.
DEFAULT_IK = IKTable()


def read_ik(raw: Mapping[str, object] | IKTable, *, where: str = "ik") -> IKTable:
    """``raw`` (a task file's ``[ik]`` table) parsed, or :class:`~robosculpt.errors.InvalidInput` naming the key.

    Args:
        raw: The table as read from TOML (or an :class:`IKTable`, returned as is).
        where: The prefix of the fields the errors name (``""`` for keyword arguments).

    Raises:
        InvalidInput: an unknown key, a value of the wrong type, out of range, not finite, or not one of
            the accepted words (the error names the field, the value and what was expected).
    """
    if isinstance(raw, IKTable):
        return raw
    return parse(IKTable, dict(raw), where=where)
