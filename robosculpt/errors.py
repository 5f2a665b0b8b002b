"""One exception hierarchy for the whole package.

Every error raised for a user's mistake or an infeasible request is a
:class:`RobosculptError`. Each carries the context a user needs to fix the
input: the field (a TOML key, a joint name, a CLI option), the offending
value, what was expected, and for trajectories the time at which it happened.
The CLI prints ``str(error)`` as one line and exits non-zero.
"""

from __future__ import annotations


class RobosculptError(Exception):
    """Base class of every error raised by robosculpt.

    Args:
        message: What went wrong, in one sentence.
        field: Name of the input field (TOML key, joint, option), if any.
        value: The offending value, if any.
        expected: What would have been accepted, if it can be said briefly.
        time: Time (s) along a trajectory at which the problem occurred.
        index: Sample index along a trajectory at which it occurred.
        result: What was computed before the problem (e.g. the partial
            :class:`~robosculpt.ik.IKResult` of a run that stopped early).
        state: The state at the failing step (e.g. the :class:`~robosculpt.ik.StepState`
            of :class:`~robosculpt.ik.OnlineIK`).
    """

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        value: object = None,
        expected: str | None = None,
        time: float | None = None,
        index: int | None = None,
        result: object = None,
        state: object = None,
    ) -> None:
        self.message = message
        self.field = field
        self.value = value
        self.expected = expected
        self.time = time
        self.index = index
        self.result = result
        self.state = state
        super().__init__(self._render())

    def named(self, field: str | None, *, message: str | None = None, expected: str | None = None) -> RobosculptError:
        """The same error (same class, value, time, result) with its field named ``field`` (and, when given, its
        message and expected reworded): the CLI names a flag (``--lock``) where a library layer named its
        argument (``lock``)."""
        new = type(self).__new__(type(self))  # not copy.copy: tblib (through distributed) reduces exceptions its way
        new.__dict__.update(self.__dict__)
        new.field = field
        new.message = self.message if message is None else message
        new.expected = self.expected if expected is None else expected
        new.args = (new._render(),)
        return new

    def _render(self) -> str:
        parts: list[str] = []
        if self.field is not None:
            parts.append(f"{self.field}: ")
        parts.append(self.message)
        if self.value is not None:
            parts.append(f" (got {self.value!r}")
            parts.append(f", expected {self.expected})" if self.expected else ")")
        elif self.expected:
            parts.append(f" (expected {self.expected})")
        if self.time is not None:
            parts.append(f" at t = {self.time:.6g} s")
            if self.index is not None:
                parts.append(f" (sample {self.index})")
        return "".join(parts)


class InvalidInput(RobosculptError, ValueError):
    """A file, argument or field does not have the form or range required."""


class ModelError(RobosculptError):
    """A URDF or DH table cannot be built into a robot model."""


class InfeasibleTask(RobosculptError):
    """A task violates a feasibility condition of chapter 4 at some samples."""


class SingularConfiguration(RobosculptError):
    """J_aug is (near) singular: its smallest singular value is below threshold."""


class JointLimitViolation(RobosculptError):
    """A configuration leaves the joint limits."""


class ConvergenceError(RobosculptError):
    """An iterative solver did not reach its tolerance."""


class DivergenceError(RobosculptError):
    """A trajectory produced a non-finite value or an error past its bound."""


class ConstraintError(RobosculptError):
    """The constrained IK cannot meet its constraints: no step exists, or the path cannot go on."""


class CollisionError(RobosculptError):
    """A configuration violates a collision margin."""


class ViewerError(RobosculptError):
    """The meshcat server or the headless browser could not be started or stopped."""
