"""The ``[registration]`` table: parsed, and refused with the field, the value and what was expected."""

import math

import numpy as np
import pytest
from oracles.fiducials import octahedron, scattered, to_robot

from robosculpt.errors import InvalidInput
from robosculpt.task.registration import COLLINEAR_TOLERANCE, fiducials_from_table, placement


def table(image, robot=None, **extra):
    image = np.asarray(image, dtype=float)
    robot = to_robot(image) if robot is None else np.asarray(robot, dtype=float)
    return {"image_points": image.tolist(), "robot_points": robot.tolist(), "fle": 0.0002, **extra}


def refused(raw):
    with pytest.raises(InvalidInput) as err:
        fiducials_from_table(raw)
    return err.value


def test_a_table_parses_with_the_default_confidence():
    f = fiducials_from_table(table(octahedron()))
    assert f.count == 6 and f.fle == 0.0002 and f.confidence == 0.997
    np.testing.assert_array_equal(f.image, octahedron())
    assert fiducials_from_table(table(octahedron(), confidence=0.9)).confidence == 0.9


def test_fewer_than_three_fiducials_are_refused():
    err = refused(table(octahedron()[:2]))
    assert err.field == "registration.image_points" and err.value == 2 and ">= 3" in err.expected


def test_a_thousand_and_one_fiducials_are_refused():
    image = scattered(0, n=1001)
    err = refused(table(image))
    assert err.field == "registration.image_points" and "1000" in err.expected


def test_mismatched_counts_are_refused():
    image = octahedron()
    err = refused(table(image, to_robot(image)[:5]))
    assert err.field == "registration.robot_points" and err.value == 5 and "6 points" in err.expected


@pytest.mark.parametrize("offset_mm", [0.0, 0.5])  # exactly on a line, and 0.5 mm off a 100 mm line
def test_collinear_fiducials_are_refused(offset_mm):
    image = np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0], [25, offset_mm, 0], [75, -offset_mm, offset_mm]])
    err = refused(table(image))
    assert err.field == "registration.image_points" and "collinear" in err.message
    ratio = float(err.value.split()[-1])
    assert ratio < COLLINEAR_TOLERANCE


def test_nearly_collinear_but_spread_enough_is_accepted():
    # 5 mm off a 100 mm line: the second singular value is a few % of the first
    image = np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0], [25, 5, 0], [75, -5, 5]])
    s = np.linalg.svd(image - image.mean(0), compute_uv=False)
    assert s[1] / s[0] > COLLINEAR_TOLERANCE
    assert fiducials_from_table(table(image)).count == 5


def test_a_duplicate_fiducial_is_refused():
    image = scattered(1, 5)
    image[3] = image[1]
    err = refused(table(image))
    assert err.field == "registration.image_points[3]" and "1 and 3" in err.message


def test_nan_is_refused_by_its_index():
    raw = table(octahedron())
    raw["image_points"][2][1] = math.nan
    err = refused(raw)
    assert err.field == "registration.image_points[2][1]" and "finite" in err.message


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("fle", 0.0, "registration.fle"),
        ("fle", -1e-4, "registration.fle"),
        ("confidence", 1.0, "registration.confidence"),
        ("confidence", 0.0, "registration.confidence"),
        ("scale", 1.0, "registration.scale"),
    ],
)
def test_out_of_range_and_unknown_keys_are_refused(key, value, field):
    err = refused({**table(octahedron()), key: value})
    assert err.field == field


def test_a_point_of_two_coordinates_is_refused():
    raw = table(octahedron())
    raw["robot_points"][4] = [0.1, 0.2]
    err = refused(raw)
    assert err.field == "registration.robot_points[4]"


def test_robot_points_in_millimetres_are_refused():
    image = scattered(2)
    err = refused(table(image, to_robot(image) * 1e3))
    assert err.field == "registration.robot_points" and "mm" in err.expected


def test_placement_gives_the_known_transform_and_names_the_mirror():
    from oracles.fiducials import ROTATION, TRANSLATION

    R, o = placement(table(scattered(3)))
    np.testing.assert_allclose(R, ROTATION, atol=1e-12)
    np.testing.assert_allclose(o, TRANSLATION, atol=1e-12)
    image = scattered(3)
    mirrored = image * [-1, 1, 1]
    with pytest.raises(InvalidInput) as err:
        placement(table(mirrored, to_robot(image)))
    assert err.value.field == "registration.robot_points" and "mirrored" in err.value.message
