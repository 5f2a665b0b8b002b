"""The task file's ``[registration]`` table: fiducials in the image and at the robot (issue 24, item 2).

::

    [registration]
    image_points = [[-61.2, 20.4, 33.0], ...]    # fiducials in image coordinates (LPS, mm)
    robot_points = [[0.412, -0.031, 0.198], ...] # the same fiducials in the robot's base frame (m), same order
    fle = 0.0002                                  # fiducial localisation error, RMS of the 3-D error (m)
    confidence = 0.997                            # of the inflated critical margins (default)

Types, signs and unknown keys are checked by :func:`~robosculpt._tables.parse`; :func:`fiducials_from_table`
then checks what joins the fields, each refusal naming the field, the value and what was expected:

* at least :data:`MIN_FIDUCIALS` fiducials, and as many robot points as image points;
* no two fiducials of one set closer than :data:`DUPLICATE_DISTANCE` (1 um): a repeated point adds no
  constraint and usually is a copy-paste slip;
* not (nearly) collinear: the centred points' second singular value at least :data:`COLLINEAR_TOLERANCE`
  (1 %) of the largest. Below it the rotation about the fiducials' line is set by less than 1 % of their
  spread: Fitzpatrick's TRE grows as the inverse square of that ratio (10^4 times the FLE^2/N scale at
  1 %), so a plan on it would be meaningless. Three or more fiducials are always coplanar; coplanar
  layouts are accepted (the sign correction of :mod:`~robosculpt.task.registration.rigid` handles them);
* the two sets of one scale: the robot points' RMS spread about their centroid within a factor
  :data:`SCALE_TOLERANCE` of the image points' (mm read as m): robot points typed in mm, or image points
  in m, differ by 1000.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np

from ..._tables import Meta, Table, parse
from ...errors import InvalidInput

__all__ = [
    "RegistrationTable",
    "Fiducials",
    "fiducials_from_table",
    "check_fiducials",
    "MIN_FIDUCIALS",
    "MAX_FIDUCIALS",
    "COLLINEAR_TOLERANCE",
    "DUPLICATE_DISTANCE",
    "SCALE_TOLERANCE",
    "MM",
]

#: Metres per millimetre: image coordinates are mm (LPS), robot coordinates m.
MM = 1e-3
#: Fewest fiducials of a point-based rigid registration (three non-collinear points fix a rotation).
MIN_FIDUCIALS = 3
#: Most fiducials of a table (a few to a few tens in practice; the checks compare every pair).
MAX_FIDUCIALS = 1000
#: Second singular value of the centred fiducials relative to the largest below which they are collinear.
COLLINEAR_TOLERANCE = 0.01
#: Two fiducials of one set closer than this (m; 1e-3 mm in the image) are the same point.
DUPLICATE_DISTANCE = 1e-6
#: Largest ratio of the two sets' spreads (robot m over image mm x 1e-3) before their units are refused.
SCALE_TOLERANCE = 1.5
#: Largest fiducial localisation error (m): beyond 1 cm a fiducial does not localise anything at a nerve.
MAX_FLE = 0.01

_Point = tuple[float, float, float]


class RegistrationTable(Table, frozen=True):
    """``[registration]``: the image placed at the robot by its fiducials (module docstring)."""

    image_points: Annotated[
        list[_Point], Meta(max_length=MAX_FIDUCIALS, description="fiducials in image coordinates (LPS, mm), at least 3")
    ]
    robot_points: Annotated[
        list[_Point],
        Meta(max_length=MAX_FIDUCIALS, description="the same fiducials in the robot's base frame (m), in the same order"),
    ]
    fle: Annotated[
        float, Meta(gt=0, le=MAX_FLE, description="fiducial localisation error: RMS of the 3-D error of one fiducial (m)")
    ]
    confidence: Annotated[
        float,
        Meta(gt=0, lt=1, description="probability each inflated critical margin covers the registration error"),
    ] = 0.997


@dataclass(frozen=True)
class Fiducials:
    """Checked fiducials of a registration.

    Attributes:
        image: (N, 3) positions in image coordinates (LPS, mm).
        robot: (N, 3) the same fiducials in the robot's base frame (m).
        fle: RMS fiducial localisation error (m), of the 3-D error vector.
        confidence: Of the inflated margins, in (0, 1).
    """

    image: np.ndarray
    robot: np.ndarray
    fle: float
    confidence: float = 0.997

    @property
    def count(self) -> int:
        """N, the number of fiducials."""
        return int(self.image.shape[0])


def fiducials_from_table(raw: Mapping[str, Any], *, where: str = "registration") -> Fiducials:
    """A task file's ``[registration]`` (as read from TOML) as checked :class:`Fiducials`.

    Raises:
        InvalidInput: a key is unknown, missing, of the wrong type or out of range, or the fiducials are
            too few, of mismatched counts, repeated, (nearly) collinear or of different scales.
    """
    table = parse(RegistrationTable, raw, where=where)
    image = np.array(table.image_points, dtype=float).reshape(-1, 3)
    robot = np.array(table.robot_points, dtype=float).reshape(-1, 3)
    return check_fiducials(image, robot, table.fle, table.confidence, where=where)


def check_fiducials(image: np.ndarray, robot: np.ndarray, fle: float, confidence: float = 0.997, *, where: str = "") -> Fiducials:
    """``image`` (mm) and ``robot`` (m) checked as a registration's fiducials (module docstring's rules).

    Args:
        image: (N, 3) image coordinates (LPS, mm).
        robot: (N, 3) robot base frame (m).
        fle: RMS fiducial localisation error (m), > 0.
        confidence: In (0, 1).
        where: Prefix of the fields named in errors (``"registration"``).

    Raises:
        InvalidInput: as :func:`fiducials_from_table`, or a non-finite value.
    """
    name = (lambda key: f"{where}.{key}") if where else (lambda key: key)
    image = np.asarray(image, dtype=float)
    robot = np.asarray(robot, dtype=float)
    for key, pts in (("image_points", image), ("robot_points", robot)):
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InvalidInput("has the wrong shape", field=name(key), value=pts.shape, expected="(N, 3)")
        if not np.isfinite(pts).all():
            bad = int(np.argwhere(~np.isfinite(pts))[0, 0])
            raise InvalidInput("must be finite", field=f"{name(key)}[{bad}]", value=str(pts[bad].tolist()))
    if not (np.isfinite(fle) and fle > 0):
        raise InvalidInput("out of range", field=name("fle"), value=float(fle), expected="> 0 (m)")
    if not (np.isfinite(confidence) and 0 < confidence < 1):
        raise InvalidInput("out of range", field=name("confidence"), value=float(confidence), expected="in (0, 1)")
    n = image.shape[0]
    if n < MIN_FIDUCIALS:
        raise InvalidInput("too few fiducials", field=name("image_points"), value=n, expected=f">= {MIN_FIDUCIALS} points")
    if n > MAX_FIDUCIALS:
        raise InvalidInput("too many fiducials", field=name("image_points"), value=n, expected=f"<= {MAX_FIDUCIALS} points")
    if robot.shape[0] != n:
        raise InvalidInput(
            "one robot point per image point, in the same order",
            field=name("robot_points"),
            value=robot.shape[0],
            expected=f"{n} points, as image_points",
        )
    for key, pts, scale, unit in (("image_points", image, 1 / MM, "mm"), ("robot_points", robot, 1.0, "m")):
        _check_distinct(pts, DUPLICATE_DISTANCE * scale, name(key), unit)
        ratio = _collinearity(pts)
        if ratio < COLLINEAR_TOLERANCE:
            raise InvalidInput(
                "the fiducials are (nearly) collinear: the rotation about their line is undetermined",
                field=name(key),
                value=f"second/first singular value {ratio:.3g}",
                expected=f">= {COLLINEAR_TOLERANCE:g} (spread the fiducials off one line)",
            )
    spread_image = _spread(image) * MM
    spread_robot = _spread(robot)
    ratio = spread_robot / spread_image
    if not 1 / SCALE_TOLERANCE <= ratio <= SCALE_TOLERANCE:
        raise InvalidInput(
            "the fiducials' spreads differ: a rigid registration keeps distances",
            field=name("robot_points"),
            value=f"RMS spread {spread_robot:.4g} m against the image's {spread_image:.4g} m",
            expected="robot_points in m and image_points in mm, in the same order",
        )
    return Fiducials(image.copy(), robot.copy(), float(fle), float(confidence))


def _spread(points: np.ndarray) -> float:
    """RMS distance of ``points`` from their centroid."""
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def _collinearity(points: np.ndarray) -> float:
    """Second singular value of the centred ``points`` over the largest (0 on a line, 1 for a round layout)."""
    s = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return float(s[1] / s[0]) if s[0] > 0 else 0.0


def _check_distinct(points: np.ndarray, tolerance: float, field: str, unit: str) -> None:
    gaps = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    gaps[np.diag_indices(len(points))] = np.inf
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    if gaps[i, j] < tolerance:
        i, j = min(i, j), max(i, j)
        raise InvalidInput(
            f"fiducials {i} and {j} are the same point",
            field=f"{field}[{j}]",
            value=str(points[j].tolist()),
            expected=f"distinct points (>= {tolerance:g} {unit} apart)",
        )
