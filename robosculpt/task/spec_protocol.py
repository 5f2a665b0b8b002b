"""What the IK, the analyses and the views ask of a task specification of either kind (issue 14).

:class:`~robosculpt.task.spec.TaskSpec` (the thesis's cone, or one section of a mesh) and
:class:`~robosculpt.task.mesh_task.MeshTaskSpec` (a mesh cavity milled in layers) both have it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from ..model.robot import Robot
    from .cavity import Cone
    from .sampling import DesiredState, Task

__all__ = ["AnyTaskSpec"]


@runtime_checkable
class AnyTaskSpec(Protocol):
    """A task specification: named, sampled at ``rate`` (Hz) over ``duration`` (s), with its ``[ik]`` and ``[patient]``."""

    @property
    def name(self) -> str: ...

    @property
    def rate(self) -> float: ...

    @property
    def ik(self) -> dict[str, Any]: ...

    @property
    def patient(self) -> dict[str, Any]: ...

    @property
    def stroke(self) -> tuple[float, float]: ...

    @property
    def check(self) -> bool: ...

    @property
    def cone(self) -> Cone:
        """The cone of the task, or of the mesh cavity's access frame (the head is placed at it)."""

    @property
    def duration(self) -> float: ...

    @property
    def samples(self) -> int: ...

    def evaluate(self, t: Any) -> DesiredState:
        """The desired task at times t (s), vectorised."""

    def sample(self, check: bool | None = None) -> Task:
        """The task's arrays at its rate."""

    def with_rate(self, rate: float) -> AnyTaskSpec: ...

    def with_ik(self, ik: dict[str, Any]) -> AnyTaskSpec: ...

    def for_robot(self, robot: Robot) -> AnyTaskSpec: ...

    def with_cone(self, **changes: Any) -> AnyTaskSpec: ...
