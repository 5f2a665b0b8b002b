"""A run as the scene sees it (:class:`RunView`), what the scene draws (:class:`SceneOptions`), decimation."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import schema
from .._validate import finite_number, positive_int
from ..errors import InvalidInput
from ..ik.failure import Failure
from ..ik.result import IKResult
from ..task.cone.cavity import Cone
from ..task.mesh.cavity import meshes_from_arrays
from ..task.patient import PatientModel
from .text import failure_text

__all__ = ["RunView", "SceneOptions", "decimate"]


def decimate(n: int, max_points: int) -> np.ndarray:
    """Indices of the kept samples: every k-th with k = ceil(n / max_points), and the last one."""
    n = int(n)
    max_points = positive_int(max_points, "max_points")
    if n <= 0:
        return np.zeros(0, dtype=int)
    stride = max(1, -(-n // max_points))
    return np.unique(np.r_[np.arange(0, n, stride), n - 1])


@dataclass(frozen=True)
class RunView:
    """A joint trajectory, with its task when it has one, as the scene needs it.

    Attributes:
        name: task name (page title).
        t: times (s), (N,); q: joint values (rad, m), (N, n_joints), any robot.
        p_desired: desired tool-tip positions (m), (N, 3), or None (a bare joint trajectory).
        R_desired: desired orientations, (N, 3, 3), or None.
        cone: the cavity, or None (no cavity, sphere, head or desired path is drawn).
        patient: the task's ``[patient]`` table (head size, margin), {} for the defaults.
        failure: why the run stopped early, or None.
        info: (label, value) rows shown in the page's legend.
        recorded_patient: the patient model a run file records (it wins over ``patient``).
        meshes: (name, vertices, faces) of a mesh cavity and its critical structures (drawn instead of the cone).
        layers: the layer of each sample of a mesh task (N,), or None.
        extras: further scene items drawn with the run (:mod:`robosculpt.view.scene_items`: a simulated cut's
            surfaces, :meth:`with_cut`).
    """

    name: str
    t: np.ndarray
    q: np.ndarray
    p_desired: np.ndarray | None
    R_desired: np.ndarray | None
    cone: Cone | None
    patient: dict[str, Any] = field(default_factory=dict)
    failure: str | None = None
    info: tuple[tuple[str, str], ...] = ()
    recorded_patient: PatientModel | None = None
    meshes: tuple[tuple[str, np.ndarray, np.ndarray], ...] = ()
    layers: np.ndarray | None = None
    extras: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        for name in ("t", "q", "p_desired", "R_desired"):
            value = getattr(self, name)
            if value is None and name in ("p_desired", "R_desired"):
                continue
            try:
                object.__setattr__(self, name, np.asarray(value, dtype=float))
            except (TypeError, ValueError) as exc:
                raise InvalidInput(f"not a numeric array: {exc}", field=name) from None
        object.__setattr__(self, "patient", dict(self.patient or {}))
        n = self.t.shape[0] if self.t.ndim == 1 else -1
        joints = self.q.shape[1] if self.q.ndim == 2 else -1
        checks = [("t", self.t, (n,)), ("q", self.q, (n, joints))]
        if self.p_desired is not None:
            checks.append(("p", self.p_desired, (n, 3)))
        if self.R_desired is not None:
            checks.append(("R", self.R_desired, (n, 3, 3)))
        for name, arr, shape in checks:
            if n < 1 or joints < 1 or arr.shape != shape:
                raise InvalidInput("array has the wrong shape", field=name, value=arr.shape, expected=str(shape))
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))[0])
                raise InvalidInput("array holds NaN or inf", field=name, value=f"sample {bad}", expected="finite values")
        if n > 1 and not np.all(np.diff(self.t) > 0):
            k = int(np.flatnonzero(np.diff(self.t) <= 0)[0])
            raise InvalidInput("times must increase", field="t", value=f"t[{k + 1}] = {self.t[k + 1]:g} after {self.t[k]:g}")

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def with_cut(self, cut: Mapping[str, Any], source: str = "cut file") -> RunView:
        """The run with a simulated cut's removed volume and residual material (a ``cut`` file's arrays, of this
        run's cavity: its ``cut_source`` is not opened).

        Raises:
            InvalidInput: the cut is of another cavity than the run's.
        """
        from .scene_items import cut_items

        mine = self.meshes[0][1] if self.meshes else None
        theirs = np.asarray(cut[schema.CAVITY_VERTICES]) if schema.CAVITY_VERTICES in cut else None
        if mine is None or theirs is None or mine.shape != theirs.shape or not np.allclose(mine, theirs, rtol=0.0, atol=1e-9):
            raise InvalidInput(
                "the cut is not of this run's cavity",
                field=f"{source}: {schema.CAVITY_VERTICES}",
                value=None if theirs is None else theirs.shape,
                expected="the run's cavity" if mine is None else f"the run's {len(mine)} cavity vertices",
            )
        info = self.info + (
            ("cut", f"uncut {float(cut[schema.UNCUT_FRACTION]):.1%}, max overcut {float(cut[schema.MAX_OVERCUT]) * 1e3:.3f} mm"),
        )
        return replace(self, extras=self.extras + tuple(cut_items(cut, path=False)), info=info)

    def patient_model(self) -> PatientModel | None:
        """The patient the run was checked against: as recorded, else placed at the cone, else None."""
        if self.recorded_patient is not None:
            return self.recorded_patient
        return None if self.cone is None else PatientModel.for_cone(self.cone, self.patient)

    def between(self, start: float, end: float) -> RunView:
        """The samples with start <= t <= end (s), e.g. to look at a collision closely."""
        keep = (self.t >= start) & (self.t <= end)
        if not keep.any():
            raise InvalidInput(
                "no samples in this time window",
                field="time window",
                value=(start, end),
                expected=f"within [{self.t[0]:g}, {self.t[-1]:g}] s",
            )
        info = tuple((k, v) for k, v in self.info if k != "samples")
        info = (("samples", f"{int(keep.sum())} of {self.n}, t = {start:g} to {end:g} s"),) + info
        p = None if self.p_desired is None else self.p_desired[keep]
        R = None if self.R_desired is None else self.R_desired[keep]
        return replace(self, t=self.t[keep], q=self.q[keep], p_desired=p, R_desired=R, info=info)

    @classmethod
    def from_result(cls, result: IKResult, patient: dict[str, Any] | None = None) -> RunView:
        """From an :class:`~robosculpt.ik.IKResult` (its task's first N samples)."""
        task = result.task
        n = result.n
        ep, eo, _ = result.max_errors()
        info = (
            ("samples", f"{n} ({result.integrator} at {result.rate:g} Hz)"),
            ("max |e_p|", f"{ep:.3g} m"),
            ("max |e_o|", f"{eo:.3g} rad"),
        )
        at = along(task.t, result.extras.get(schema.PATH_TIME), n)
        return cls(
            task.spec.name,
            result.t,
            result.q,
            task.p[at],
            task.R[at],
            task.cone,
            dict(patient if patient is not None else task.spec.patient),
            None if result.failure is None else failure_text(result.failure),
            info,
            meshes=tuple(meshes_from_arrays(task.extras)),
            layers=task.extras[schema.LAYER][at] if schema.LAYER in task.extras else None,
        )

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any], source: str = "file") -> RunView:
        """From a run file's arrays: ``t`` and ``q`` (any robot), and the task's ``p``, ``R`` and cone when present.

        The head is the patient the file records, else placed at the cone with the default sizes.
        """
        need = (schema.T, schema.Q)
        missing = [k for k in need if k not in data]
        if missing:
            raise InvalidInput(
                "not a joint trajectory: the file lacks arrays",
                field=source,
                value=missing,
                expected="a RUN.npz of robosculpt ik",
            )
        cone = Cone.from_arrays(data, source) if any(k in data for k in schema.CONE) else None
        n = data[schema.T].shape[0]
        patient = {"margin": float(data[schema.COLLISION_MARGIN])} if schema.COLLISION_MARGIN in data else {}
        info = [("samples", str(n))]
        if schema.ERR_POS in data:
            info.append(("max |e_p|", f"{np.linalg.norm(data[schema.ERR_POS], axis=1).max():.3g} m"))
        if schema.ERR_ORI in data:
            info.append(("max |e_o|", f"{np.linalg.norm(data[schema.ERR_ORI], axis=1).max():.3g} rad"))
        failure = None
        if schema.FAILURE_MESSAGE in data:
            stopped = Failure(
                str(data.get(schema.FAILURE_KIND, "")),
                int(data.get(schema.FAILURE_INDEX, n)),
                float(data[schema.FAILURE_TIME]),
                str(data[schema.FAILURE_MESSAGE]),
            )
            failure = failure_text(stopped)
        name = str(data[schema.TASK_NAME]) if schema.TASK_NAME in data else Path(source).stem
        recorded = PatientModel.from_arrays(data, source)
        task_t = data[schema.TASK_T] if schema.TASK_T in data else data[schema.T]
        at = along(np.asarray(task_t), data.get(schema.PATH_TIME), n)
        return cls(
            name,
            data[schema.T],
            data[schema.Q],
            data[schema.P][at] if schema.P in data else None,
            data[schema.R][at] if schema.R in data else None,
            cone,
            patient,
            failure,
            tuple(info),
            recorded,
            tuple(meshes_from_arrays(data)),
            data[schema.LAYER][at] if schema.LAYER in data else None,
        )


def along(task_t: np.ndarray, path_time: npt.ArrayLike | None, n: int) -> np.ndarray:
    """The task sample each of a run's ``n`` samples tracked: the k-th (a thesis run), or the nearest to the
    constrained run's path time (which slows and so takes more steps than the task has samples)."""
    if path_time is None:
        return np.arange(n)
    m = len(task_t)
    return np.clip(np.rint(np.interp(np.asarray(path_time, dtype=float), task_t, np.arange(m))), 0, m - 1).astype(np.int64)


@dataclass(frozen=True)
class SceneOptions:
    """What the scene draws and how the run is replayed.

    Attributes:
        path_points: most vertices per path line (see :func:`decimate`).
        tool_axes: number of desired tool-axis traces.
        tool_axis_length: length L of each trace (m); None: the cone height h_c.
        fps: animation frames per second of playback.
        speed: run seconds per playback second.
        show_arm, show_cavity, show_sphere, show_head: initial visibility of the arm, the cavity
            (cone, section, opening), the clearance sphere and the head (all toggle in meshcat's GUI).
        collisions: compute the witness segment and the red links (needs coal).
        triad_scale: length of the frame triads (m).
    """

    path_points: int = 4000
    tool_axes: int = 40
    tool_axis_length: float | None = None
    fps: float = 20.0
    speed: float = 1.0
    show_arm: bool = True
    show_cavity: bool = True
    show_sphere: bool = True
    show_head: bool = True
    collisions: bool = True
    triad_scale: float = 0.02

    def __post_init__(self) -> None:
        positive_int(self.path_points, "path_points")
        positive_int(self.tool_axes, "tool_axes")
        finite_number(self.fps, "fps", positive=True)
        finite_number(self.speed, "speed", positive=True)
        finite_number(self.triad_scale, "triad_scale", positive=True)
        if self.tool_axis_length is not None:
            finite_number(self.tool_axis_length, "tool_axis_length", positive=True)
