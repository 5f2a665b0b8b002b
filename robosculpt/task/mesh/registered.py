"""A mesh cavity placed by ``[registration]``: the image at the robot by its fiducials, the critical margins
inflated by the registration error, and what the run records of it (issue 24, items 2 and 4).

With ``[registration]`` in a task file (:mod:`robosculpt.task.registration`), the cavity's file is in image
coordinates (LPS, mm) and the fiducials' rigid fit places it at the robot in place of ``[cavity] origin`` /
``rotation`` (giving both is refused, naming the field). Each ``[[critical]]`` margin used in planning becomes
``margin + k TRE_rms`` (:func:`~robosculpt.task.registration.inflate_margins`); the task's arrays then record
the fiducials, the fit's residuals, FRE, the predicted TRE, each structure's k and the inflated margins
(``critical_margins``; the margins as given in ``critical_registration``), so that a run's report can check the
achieved path by Monte Carlo (:func:`registration_from_arrays`) without the task file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ... import schema
from ...errors import InvalidInput
from ..registration import Fiducials, MarginRecord, RigidRegistration, check_fiducials, inflate_margins, registration_from_table

__all__ = ["Registered", "registered_fit", "registered_margins", "registration_from_arrays", "RunRegistration"]

#: Metres per millimetre.
MM = 1e-3


@dataclass(frozen=True, eq=False)
class Registered:
    """What ``[registration]`` did to a task: the fiducials, the fit, and the inflated margins (their record)."""

    fiducials: Fiducials
    record: MarginRecord

    @property
    def fit(self) -> RigidRegistration:
        return self.record.registration

    def moved(self, move: Callable[[np.ndarray], np.ndarray], turn: np.ndarray) -> Registered:
        """The record of the same registration with the patient moved by the rigid map ``move`` (points, m) of
        rotation ``turn``: the fiducials as they would be measured there and the fit composed with the move
        (x -> turn (R a + t) + shift); the residuals, FRE and TRE do not change under a rigid motion."""
        fit = self.fit
        moved_fit = replace(fit, rotation=turn @ fit.rotation, translation=move(fit.translation))
        return Registered(
            replace(self.fiducials, robot=move(np.asarray(self.fiducials.robot, dtype=float))),
            replace(self.record, registration=moved_fit),
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """The task's registration arrays (:data:`robosculpt.schema.REGISTRATION_FIGURES`, ...)."""
        r = self.record
        figures = [r.fle, r.confidence, r.fre, r.expected_fre, r.tre_cavity, r.tre_cavity_largest, r.k_isotropic]
        out = {
            schema.REGISTRATION_IMAGE_POINTS: np.asarray(self.fiducials.image, dtype=float),
            schema.REGISTRATION_ROBOT_POINTS: np.asarray(self.fiducials.robot, dtype=float),
            schema.REGISTRATION_RESIDUALS: np.asarray(self.fit.residuals, dtype=float),
            schema.REGISTRATION_FIGURES: np.array(figures, dtype=float),
        }
        if r.margins:
            out[schema.CRITICAL_REGISTRATION] = np.array(
                [[m.margin, m.tre, m.tre_largest, m.sigma_worst, m.k] for m in r.margins], dtype=float
            )
        return out


def registered_fit(tables: Mapping[str, Any], origin: Any, rotation: Any) -> tuple[Fiducials, RigidRegistration] | None:
    """The fiducials and their fit when the task file has ``[registration]`` (None without it).

    Args:
        tables: The task file's tables.
        origin, rotation: ``[cavity] origin`` and ``rotation`` as given (None when absent).

    Raises:
        InvalidInput: ``[registration]`` with ``origin`` or ``rotation`` (naming it), or a bad ``[registration]``.
    """
    raw = tables.get("registration")
    if raw is None:
        return None
    for key, value in (("origin", origin), ("rotation", rotation)):
        if value is not None:
            raise InvalidInput(
                "the image is placed twice",
                field=f"cavity.{key}",
                value=str(value),
                expected="[registration] (the fiducials place the image) or [cavity] origin and rotation, not both",
            )
    return registration_from_table(raw)


def registered_margins(
    fiducials: Fiducials,
    fit: RigidRegistration,
    structures: Sequence[tuple[str, Any, float]],
    cavity: Any,
) -> tuple[Registered, tuple[tuple[str, Any, float], ...]]:
    """The structures' margins inflated by k TRE_rms (:func:`~robosculpt.task.registration.inflate_margins`).

    Args:
        fiducials, fit: The checked ``[registration]`` and its fit.
        structures: (name, mesh in image coordinates (m), margin (m)) of each ``[[critical]]``.
        cavity: The cavity's mesh in image coordinates (m).

    Returns:
        The record, and the structures with their inflated margins (what the planner keeps).
    """
    given = [(name, np.asarray(mesh.vertices, dtype=float) / MM, margin) for name, mesh, margin in structures]
    record = inflate_margins(fiducials, given, np.asarray(cavity.vertices, dtype=float) / MM, registration=fit)
    inflated = tuple((name, mesh, m.inflated) for (name, mesh, _), m in zip(structures, record.margins, strict=True))
    return Registered(fiducials, record), inflated


@dataclass(frozen=True)
class RunRegistration:
    """A run's registration, from its arrays: the fiducials, and the cavity and structures in image coordinates.

    Attributes:
        fiducials: As the task file gave them.
        structures: (name, vertices (K, 3) mm, the margin as given (m)) per critical structure.
        cavity_mm: The cavity's vertices (M, 3) in image coordinates (mm).
    """

    fiducials: Fiducials
    structures: tuple[tuple[str, np.ndarray, float], ...]
    cavity_mm: np.ndarray


def registration_from_arrays(data: Mapping[str, Any], source: str = "run") -> RunRegistration | None:
    """The registration a run records (None when its task had no ``[registration]``).

    Raises:
        InvalidInput: the registration arrays are incomplete or inconsistent (naming the array).
    """
    if schema.REGISTRATION_IMAGE_POINTS not in data:
        return None
    for key in (schema.REGISTRATION_ROBOT_POINTS, schema.REGISTRATION_FIGURES, schema.IMAGE_FRAME, schema.CAVITY_VERTICES):
        if key not in data:
            raise InvalidInput("the run's registration is incomplete", field=f"{source}: {key}", expected="present")
    figures = np.asarray(data[schema.REGISTRATION_FIGURES], dtype=float).ravel()
    names = schema.REGISTRATION_FIGURE_NAMES
    fle, confidence = float(figures[names.index("fle")]), float(figures[names.index("confidence")])
    fiducials = check_fiducials(
        np.asarray(data[schema.REGISTRATION_IMAGE_POINTS], dtype=float),
        np.asarray(data[schema.REGISTRATION_ROBOT_POINTS], dtype=float),
        fle,
        confidence,
        where=source,
    )
    frame = np.asarray(data[schema.IMAGE_FRAME], dtype=float)
    R, o = frame[:, :3], frame[:, 3]

    def to_mm(points: Any) -> np.ndarray:
        return ((np.asarray(points, dtype=float) - o) @ R) / MM

    structures: list[tuple[str, np.ndarray, float]] = []
    if schema.CRITICAL_NAMES in data:
        if schema.CRITICAL_REGISTRATION not in data:
            raise InvalidInput(
                "the run's registration is incomplete", field=f"{source}: {schema.CRITICAL_REGISTRATION}", expected="present"
            )
        given = np.asarray(data[schema.CRITICAL_REGISTRATION], dtype=float)[:, schema.CRITICAL_REGISTRATION_NAMES.index("margin")]
        verts = np.asarray(data[schema.CRITICAL_VERTICES], dtype=float)
        faces = np.asarray(data[schema.CRITICAL_FACES])
        owner = np.asarray(data[schema.CRITICAL_FACE_OWNER])
        for i, name in enumerate(str(n) for n in np.asarray(data[schema.CRITICAL_NAMES]).ravel()):
            used = np.unique(faces[owner == i])
            structures.append((name, to_mm(verts[used]), float(given[i])))
    return RunRegistration(fiducials, tuple(structures), to_mm(data[schema.CAVITY_VERTICES]))
