"""Fiducial layouts and a known transform for the registration tests, and a hand-computed TRE.

The octahedron: 6 fiducials at +/- a on each image axis. Its centroid is 0, its principal axes the image
axes, and each fiducial's squared distance from an axis is 0 (the 2 on it) or a^2 (the 4 off it):
f_k^2 = 4 a^2 / 6 = 2 a^2 / 3 for every k. Fitzpatrick's formula at a target r = (x, y, z) then reads
TRE^2 = FLE^2 / 6 (1 + (1/3) ((y^2 + z^2) + (x^2 + z^2) + (x^2 + y^2)) / (2 a^2 / 3))
      = FLE^2 / 6 (1 + |r|^2 / a^2).
"""

import numpy as np
from scipy.spatial.transform import Rotation

#: A placement of the image at the robot: x_robot = R x_image(m) + t.
ROTATION = Rotation.from_euler("zyx", [0.7, -0.4, 1.9]).as_matrix()
TRANSLATION = np.array([0.412, -0.031, 0.198])


def octahedron(a_mm=60.0):
    """The 6 fiducials at +/- a (mm) on the image axes."""
    return np.vstack([np.eye(3), -np.eye(3)]) * a_mm


def octahedron_tre(fle, a_mm, target_mm):
    """Fitzpatrick's RMS TRE (m) at ``target_mm`` for :func:`octahedron` (module docstring)."""
    r2 = np.sum(np.asarray(target_mm, dtype=float) ** 2, axis=-1)
    return np.sqrt(fle**2 / 6 * (1 + r2 / a_mm**2))


def scattered(seed, n=8, extent_mm=(60.0, 50.0, 40.0), centre_mm=(-40.0, 25.0, 30.0)):
    """``n`` fiducials uniform in a box of half-sizes ``extent_mm`` about ``centre_mm`` (a head's screws)."""
    rng = np.random.default_rng(seed)
    return np.asarray(centre_mm) + rng.uniform(-1, 1, (n, 3)) * np.asarray(extent_mm)


def elongated(seed, n=7):
    """``n`` fiducials along a 160 mm bar, 20 mm wide and 14 mm thick: TRE grows fast across it."""
    return scattered(seed, n, extent_mm=(80.0, 10.0, 7.0), centre_mm=(0.0, 0.0, 0.0))


def to_robot(image_mm, rotation=ROTATION, translation=TRANSLATION):
    """``image_mm`` (mm) placed at the robot (m) by the known transform."""
    return np.asarray(image_mm) * 1e-3 @ rotation.T + translation


def noisy_robot(image_mm, fle, seed):
    """:func:`to_robot` plus isotropic Gaussian noise of 3-D RMS ``fle`` (m)."""
    rng = np.random.default_rng(seed)
    return to_robot(image_mm) + rng.normal(scale=fle / np.sqrt(3), size=np.shape(image_mm))
