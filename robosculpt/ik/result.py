"""The result of an IK run (chapter 5): a joint trajectory and its diagnostics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import schema
from ..model.measures import measures_batch
from ..model.provenance import RobotRecord
from ..task.arrays import Task
from .failure import Failure
from .settings import Gains

__all__ = ["IKResult", "build_result"]


@dataclass(frozen=True)
class IKResult:
    """A joint trajectory and its diagnostics, one row per kept sample.

    Attributes:
        t: times (s), (N,).
        q: joint values (rad, m), (N, 7).
        qdot: joint rates of (5.38) at each sample, (N, 7).
        qddot: central finite difference of qdot (np.gradient), (N, 7).
        err_pos: e_p = p_d - p (m), (N, 3); err_ori: e_o of (A.27) (rad), (N, 3).
        err_pos_norm, err_ori_norm: their norms, (N,).
        err_prismatic: q7_d - q7 (m), (N,).
        sigma: singular values of J_aug, descending, (N, 7).
        manipulability: mu1 = prod(sigma) = |det J_aug|, (N,).
        condition: sigma_max / sigma_min, (N,).
        dls_active: samples where the DLS fallback was used, (N,).
        failure: None, or where and why the run stopped early.
        integrator, gains, rate: the settings of the run.
        step_time: median wall time of one integrator step (s).
        total_time: wall time of the loop (s).
        task: the task that was tracked.
        robot: the robot it was tracked with (URDF, sha256, tool frame, version).
        extras: arrays of the constrained formulation (``alpha``, ``path_time``, ``err_axis``,
            ``active``, ``min_distance_*``), written to the run file as they are.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    err_pos: np.ndarray
    err_ori: np.ndarray
    err_pos_norm: np.ndarray
    err_ori_norm: np.ndarray
    err_prismatic: np.ndarray
    sigma: np.ndarray
    manipulability: np.ndarray
    condition: np.ndarray
    dls_active: np.ndarray
    failure: Failure | None
    integrator: str
    gains: Gains
    rate: float
    step_time: float
    total_time: float
    task: Task
    robot: RobotRecord | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.failure is None

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def max_errors(self) -> tuple[float, float, float]:
        """(max |e_p| m, max |e_o| rad, max |e_q| m) over the kept samples."""
        return (float(self.err_pos_norm.max()), float(self.err_ori_norm.max()), float(np.abs(self.err_prismatic).max()))

    def arrays(self) -> dict[str, np.ndarray]:
        """Named arrays of the ``robosculpt ik`` output file (the ``run`` kind of :mod:`robosculpt.schema`)."""
        out: dict[str, np.ndarray] = dict(self.extras)
        out |= {
            schema.T: self.t,
            schema.Q: self.q,
            schema.QDOT: self.qdot,
            schema.QDDOT: self.qddot,
            schema.ERR_POS: self.err_pos,
            schema.ERR_ORI: self.err_ori,
            schema.ERR_PRISMATIC: self.err_prismatic,
            schema.SIGMA: self.sigma,
            schema.MANIPULABILITY: self.manipulability,
            schema.CONDITION: self.condition,
            schema.DLS_ACTIVE: self.dls_active,
        }
        for k, v in self.task.arrays().items():
            out[k if k not in out else schema.TASK_PREFIX + k] = v
        out[schema.TASK_T] = self.task.t
        out[schema.GAINS] = self.gains.vector()
        out[schema.INTEGRATOR] = np.array(self.integrator)
        out[schema.STEP_TIME] = np.array(self.step_time)
        if self.failure is not None:
            out[schema.FAILURE_KIND] = np.array(self.failure.kind)
            out[schema.FAILURE_INDEX] = np.array(self.failure.index)
            out[schema.FAILURE_TIME] = np.array(self.failure.time)
            out[schema.FAILURE_MESSAGE] = np.array(self.failure.message)
        out[schema.KIND] = np.array(schema.RUN.kind)
        if self.robot is not None:
            out.update(self.robot.arrays())
        return out

    def summary(self) -> dict[str, Any]:
        """Figures of the printed summary table."""
        ep, eo, eq = self.max_errors()
        k_ep = int(np.argmax(self.err_pos_norm))
        k_eo = int(np.argmax(self.err_ori_norm))
        return {
            "task": self.task.spec.name,
            "integrator": self.integrator,
            "rate_hz": self.rate,
            "samples": self.n,
            "max_err_pos_m": ep,
            "t_max_err_pos_s": float(self.t[k_ep]),
            "max_err_ori_rad": eo,
            "t_max_err_ori_s": float(self.t[k_eo]),
            "max_err_prismatic_m": eq,
            "q_min": self.q.min(axis=0),
            "q_max": self.q.max(axis=0),
            "max_abs_qdot": np.abs(self.qdot).max(axis=0),
            "max_abs_qddot": np.abs(self.qddot).max(axis=0),
            "min_sigma": float(self.sigma[:, -1].min()),
            "min_mu1": float(self.manipulability.min()),
            "step_time_us": self.step_time * 1e6,
            "total_time_s": self.total_time,
            "dls_samples": int(self.dls_active.sum()),
            "failure": None if self.failure is None else self.failure.message,
        }


def _second_derivative(qdot: np.ndarray, t: np.ndarray) -> np.ndarray:
    n = qdot.shape[0]
    if n >= 3:
        return np.gradient(qdot, t, axis=0)
    if n == 2:
        return np.repeat((qdot[1:] - qdot[:1]) / (t[1] - t[0]), 2, axis=0)
    return np.zeros_like(qdot)


def build_result(
    task: Task,
    integrator: str,
    gains: Gains,
    buffers: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    kept: int,
    failure: Failure | None,
    step_times: np.ndarray,
    total: float,
    robot: RobotRecord | None = None,
    *,
    t: np.ndarray | None = None,
    jacobian: str = "augmented",
    extras: dict[str, np.ndarray] | None = None,
) -> IKResult:
    """An :class:`IKResult` of the first ``kept`` rows of an integrator's buffers.

    Args:
        task: The tracked task.
        integrator, gains: The run's settings.
        buffers: (Q, QD, E, J, dls): joint values, rates, errors (7 each), the 6x7
            Jacobians and the DLS flags, one row per sample.
        kept: Rows to keep (from :func:`robosculpt.ik.failure.stopping_point`).
        failure: Why the run stopped, or None.
        step_times: Per-step wall times (s), or one averaged value.
        total: Wall time of the loop (s).
        robot: The robot's record (provenance).
        t: The times of the kept rows (default: the task's first ``kept`` times).
        jacobian: Which Jacobian sigma, mu1 and the condition number are of.
        extras: Further arrays, one row per kept sample.
    """
    Q, QD, E, Jall, dls = buffers
    n = kept
    t = task.t[:n] if t is None else t[:n]
    q, qdot, err = Q[:n].copy(), QD[:n].copy(), E[:n]
    m = measures_batch(Jall[:n], jacobian)
    return IKResult(
        t=t,
        q=q,
        qdot=qdot,
        qddot=_second_derivative(qdot, t),
        err_pos=err[:, :3].copy(),
        err_ori=err[:, 3:6].copy(),
        err_pos_norm=np.linalg.norm(err[:, :3], axis=1),
        err_ori_norm=np.linalg.norm(err[:, 3:6], axis=1),
        err_prismatic=err[:, 6].copy(),
        sigma=m.sigma,
        manipulability=m.mu1,
        condition=m.condition(),
        dls_active=dls[:n].copy(),
        failure=failure,
        integrator=integrator,
        gains=gains,
        rate=task.spec.rate,
        step_time=float(np.median(step_times)) if step_times.size else 0.0,
        total_time=total,
        task=task,
        robot=robot,
        extras={k: v[:n] for k, v in (extras or {}).items()},
    )
