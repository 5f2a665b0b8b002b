"""What a study asks of a design: the objective (``[objective]``) and the constraints (``[[constraint]]``)."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import InvalidInput
from .file import ConstraintKeys, ObjectiveKeys
from .metrics import Metric, metric

__all__ = ["Objective", "Constraint", "objective", "constraint"]


@dataclass(frozen=True)
class Objective:
    """The metric to maximise (``maximize=True``) or minimise."""

    metric: Metric
    maximize: bool

    def loss(self, value: float) -> float:
        """The value as a loss (lower is better)."""
        return -value if self.maximize else value


@dataclass(frozen=True)
class Constraint:
    """``metric >= bound`` (``at_least``) or ``metric <= bound`` (``at_most``)."""

    metric: Metric
    bound: float
    at_least: bool

    def violation(self, value: float) -> float:
        """0 when met, else by how much it is missed, relative to |bound| (absolute when the bound is 0)."""
        miss = (self.bound - value) if self.at_least else (value - self.bound)
        return max(0.0, miss) / (abs(self.bound) or 1.0)

    def describe(self, value: float) -> str:
        """``metric = value (needs >= bound)``: why a candidate misses it."""
        sign = ">=" if self.at_least else "<="
        return f"{self.metric.name} = {value:.6g} (needs {sign} {self.bound:g})"


def objective(keys: ObjectiveKeys) -> Objective:
    """The objective of ``[objective]``.

    Raises:
        InvalidInput: no goal or two, or an unknown metric.
    """
    given = [k for k in ("maximize", "minimize") if getattr(keys, k) is not None]
    if len(given) != 1:
        raise InvalidInput("needs one goal", field="objective", value=given, expected="maximize = METRIC or minimize = METRIC")
    (sense,) = given
    return Objective(metric(getattr(keys, sense), f"objective.{sense}"), sense == "maximize")


def constraint(i: int, keys: ConstraintKeys) -> Constraint:
    """Row ``i`` of ``[[constraint]]``.

    Raises:
        InvalidInput: an unknown metric, or no bound or two.
    """
    where = f"constraint[{i}]"
    m = metric(keys.metric, f"{where}.metric")
    bounds = [k for k in ("at_least", "at_most") if getattr(keys, k) is not None]
    if len(bounds) != 1:
        raise InvalidInput("needs one bound", field=where, value=bounds, expected="at_least = X or at_most = X")
    bound: float = getattr(keys, bounds[0])
    return Constraint(m, bound, bounds[0] == "at_least")
