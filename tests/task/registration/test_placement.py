"""The placement handed to the task: ``[registration]`` where ``[cavity] origin`` / ``rotation`` were, and the
registration's check joined for the report."""

import numpy as np
import pytest
import trimesh
from oracles.fiducials import noisy_robot, scattered, to_robot

from robosculpt.task import MeshCavity
from robosculpt.task.registration import check_fiducials, placement, register, registration_check


def test_a_cavity_placed_by_the_registration_lands_where_the_fit_maps_the_image():
    """A box cavity and a critical box given in image coordinates (mm), read in metres, placed with
    ``MeshCavity.place(origin=o, rotation=R)``: their world vertices are the fit's map of the image's points."""
    image = scattered(0)
    robot = noisy_robot(image, 0.0003, 1)
    raw = {"image_points": image.tolist(), "robot_points": robot.tolist(), "fle": 0.0003}
    R, o = placement(raw)
    cavity_mm = trimesh.creation.box(extents=[20.0, 16.0, 10.0])
    cavity_mm.apply_translation([-40.0, 25.0, 30.0])
    nerve_mm = trimesh.creation.box(extents=[2.0, 2.0, 12.0])
    nerve_mm.apply_translation([-28.0, 25.0, 28.0])
    to_m = lambda m: trimesh.Trimesh(np.asarray(m.vertices) * 1e-3, m.faces)  # noqa: E731  units = "mm"
    cavity = MeshCavity.place(
        to_m(cavity_mm), origin=o, rotation=R, access=[0.0, 0.0, 1.0], critical=(("nerve", to_m(nerve_mm), 5e-4),)
    )
    fit = register(image, robot)
    np.testing.assert_allclose(cavity.critical[0].vertices, fit.apply(nerve_mm.vertices), atol=1e-12)
    # the access direction (image S) is the fit's rotation of it
    np.testing.assert_allclose(cavity.z_axis, fit.rotation[:, 2], atol=1e-12)


def test_the_check_for_the_report():
    image = scattered(2)
    f = check_fiducials(image, to_robot(image), 0.0003)
    nerve = np.array([-40.0, 25.0, 30.0]) + np.random.default_rng(3).normal(scale=1.0, size=(40, 3))
    cavity = np.array([[-40.0, 25.0, 40.0]])
    fit = register(image, to_robot(image))
    s = np.arange(-0.01, 0.01, 1e-5)
    path = fit.apply(cavity)[0] + s[:, None] * [1.0, 0.0, 0.0]  # a segment 10 mm above the nerve's centre
    check = registration_check(f, [("nerve", nerve, 0.0005)], cavity, path, 0.001, draws=10_000, seed=4)
    assert check.prediction_error < 0.10
    (nerve_check,) = check.checks
    assert check.weakest is nerve_check and nerve_check.probability == 1.0  # ~6 mm clear against a TRE of 0.2 mm
    assert check.record.margins[0].inflated == pytest.approx(0.0005 + check.record.margins[0].k * check.record.margins[0].tre)
    text = "\n".join(check.lines())
    assert "nerve" in text and "10000 draws" in text
