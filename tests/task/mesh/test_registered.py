"""A mesh task placed by ``[registration]`` (issue 24, items 2 and 4): the fiducials' fit in place of ``origin`` /
``rotation``, the critical margins inflated by k TRE, what the task records of it, and bad tables refused.

Oracles: the typed placement (the fiducials are the image points mapped through the preset's own origin and
rotation, by trimesh's rotation matrices: with no noise the registered task must be the typed one to 1e-9 m);
Fitzpatrick, West & Maurer's TRE computed here from its closed form; the nerve pocket's closed-form signed
distance (tests/oracles/cavities.py) for the margin the burr keeps.
"""

import numpy as np
import pytest
import tomllib
from oracles import cavities
from oracles.exact_plan import segment_minimum
from oracles.registered_docs import FIDUCIALS, registered_doc, typed_placement

from robosculpt import schema
from robosculpt._resources import preset_path
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.task import spec_from_dict
from robosculpt.task.mesh.registered import registration_from_arrays
from robosculpt.task.registration import register

MASTOID = preset_path("mastoid")


def mastoid_doc():
    return tomllib.loads(MASTOID.read_text())


def fitzpatrick_tre(image_mm, fle, target_mm):
    """<TRE^2>^(1/2) = FLE sqrt((1 + sum_k d_k^2 / (3 f_k^2)) / N), from the fiducials' principal axes (m)."""
    x = np.asarray(image_mm) * 1e-3
    c = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - c)
    r = np.asarray(target_mm) * 1e-3 - c
    total = 1.0
    for k in range(3):
        axis = vt[k]
        d2 = np.sum(r**2) - (r @ axis) ** 2  # squared distance of the target from the k-th axis
        f2 = np.mean(np.sum((x - c) ** 2, axis=1) - ((x - c) @ axis) ** 2)
        total += d2 / (3 * f2)
    return fle * np.sqrt(total / len(x))


@pytest.fixture(scope="module")
def typed_and_registered():
    doc = mastoid_doc()
    base = MASTOID.parent
    return spec_from_dict(doc, base=base), spec_from_dict(registered_doc(doc), base=base)


def test_without_noise_the_registered_cavity_is_the_typed_one(typed_and_registered):
    typed, registered = typed_and_registered
    a, b = typed.cavity, registered.cavity
    assert np.abs(a.vertices - b.vertices).max() < 1e-9
    assert np.abs(a.opening_centre - b.opening_centre).max() < 1e-9
    assert np.abs(a.rotation - b.rotation).max() < 1e-9
    assert np.abs(a.critical[0].vertices - b.critical[0].vertices).max() < 1e-9
    R, o = typed_placement(mastoid_doc())
    for cavity in (a, b):  # both record where the image sits, typed or registered
        assert np.abs(cavity.arrays()[schema.IMAGE_FRAME] - np.column_stack([R, o])).max() < 1e-9
    # only the registered task inflates the nerve's margin, and records it
    assert a.critical[0].margin == 0.0004 and b.critical[0].margin > 0.0004
    assert schema.REGISTRATION_FIGURES not in a.arrays() and schema.REGISTRATION_FIGURES in b.arrays()


def test_the_margin_is_inflated_by_k_times_fitzpatricks_tre(typed_and_registered):
    _, registered = typed_and_registered
    m = registered.cavity.registration.record.margins[0]
    tre = fitzpatrick_tre(FIDUCIALS, 2e-4, m.nearest_point)
    assert m.tre == pytest.approx(tre, rel=1e-9)
    assert registered.cavity.critical[0].margin == pytest.approx(0.0004 + m.k * tre, rel=1e-12)
    arrays = registered.cavity.arrays()
    row = arrays[schema.CRITICAL_REGISTRATION][0]
    cols = schema.CRITICAL_REGISTRATION_NAMES
    assert row[cols.index("margin")] == 0.0004 and row[cols.index("tre")] == pytest.approx(tre, rel=1e-9)
    assert arrays[schema.CRITICAL_MARGINS][0] == pytest.approx(0.0004 + row[cols.index("k")] * tre, rel=1e-12)


def test_a_moved_registered_cavity_carries_its_registration_along(typed_and_registered):
    """A placement study moves a registered cavity (``with_cone``): its record is the registration of the patient
    moved there, not of the unmoved pose. Oracles: the rigid motion read off the cavity's own vertices (Kabsch,
    scipy), and the fiducials registered again from scratch."""
    from scipy.spatial.transform import Rotation

    from robosculpt.model.rotations import rot_x

    _, registered = typed_and_registered
    c = registered.cone
    moved = registered.with_cone(origin=c.origin + np.array([0.0, 0.01, 0.02]), rotation=c.rotation @ rot_x(0.1))
    a, b = registered.cavity, moved.cavity
    ca, cb = a.vertices.mean(axis=0), b.vertices.mean(axis=0)
    turn, _ = Rotation.align_vectors(b.vertices - cb, a.vertices - ca)
    R = turn.as_matrix()
    assert np.abs((a.vertices - ca) @ R.T + cb - b.vertices).max() < 1e-9  # the move is rigid
    before, after = a.registration, b.registration
    expected_robot = (np.asarray(before.fiducials.robot) - ca) @ R.T + cb
    assert np.abs(np.asarray(after.fiducials.robot) - expected_robot).max() < 1e-9
    refit = register(after.fiducials.image, after.fiducials.robot)
    assert np.abs(refit.rotation - after.fit.rotation).max() < 1e-9
    assert np.abs(refit.translation - after.fit.translation).max() < 1e-9
    assert np.abs(after.fit.apply(after.fiducials.image) - expected_robot).max() < 1e-6  # FRE-sized residuals
    np.testing.assert_allclose(after.fit.residuals, before.fit.residuals, atol=1e-12)
    assert after.record.tre_cavity == before.record.tre_cavity
    assert [m.margin for m in after.record.margins] == [m.margin for m in before.record.margins]


def test_a_run_gives_back_the_image_coordinates_and_the_margins_as_given(typed_and_registered):
    import trimesh
    from scipy.spatial import cKDTree

    def same_points(a, b):  # every point of each set within 1e-6 mm of one of the other's
        return max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()) < 1e-6

    _, registered = typed_and_registered
    back = registration_from_arrays(registered.cavity.arrays())
    stl = trimesh.load(MASTOID.parent / "mastoid" / "cavity.stl", process=False)
    nerve = trimesh.load(MASTOID.parent / "mastoid" / "nerve.stl", process=False)
    assert same_points(back.cavity_mm, np.asarray(stl.vertices))  # mm: the file's own coordinates
    name, points, margin = back.structures[0]
    assert name == "facial nerve" and margin == 0.0004
    assert same_points(points, np.asarray(nerve.vertices))
    np.testing.assert_array_equal(back.fiducials.image, FIDUCIALS)


def test_noisy_fiducials_place_the_cavity_by_their_fit():
    doc = mastoid_doc()
    noisy = registered_doc(doc, noise=2e-4, seed=3)
    spec = spec_from_dict(noisy, base=MASTOID.parent)
    fit = register(FIDUCIALS, np.array(noisy["registration"]["robot_points"]))  # the closed form, run here
    frame = spec.cavity.arrays()[schema.IMAGE_FRAME]
    assert np.abs(frame - np.column_stack([fit.rotation, fit.translation])).max() < 1e-12
    R, o = typed_placement(doc)
    shift = np.linalg.norm(frame[:, 3] - o)  # the image origin moved by the noise: a fraction of a mm, not zero
    assert 1e-6 < shift < 2e-3


def test_the_burr_keeps_the_inflated_margin_from_the_nerve_on_exact_geometry(tmp_path):
    """The nerve pocket's nerve lies 0.25 mm from the wall, inside its 0.4 mm margin: the margin binds. With an FLE
    of 0.3 mm the inflated margin is 0.65 mm (at 0.82 mm the planner refuses its own plan by 5 um, typed or
    registered); the registered plan keeps it on the nerve's closed form, the typed
    plan (margin 0.4 mm) does not, so the planner is what kept it."""
    made = cavities.nerve_pocket(tmp_path)
    doc = tomllib.loads(made.toml.read_text())
    image = FIDUCIALS * 1.5  # around the 16 mm bowl
    registered = spec_from_dict(registered_doc(doc, image=image, fle=3e-4), base=tmp_path)
    typed = spec_from_dict(doc, base=tmp_path)
    inflated = registered.cavity.critical[0].margin
    assert inflated > 0.0004 + 2e-4
    _, _, _, nerve_sdf = made.critical[0]
    R, o = registered.cavity.image_frame[:, :3], registered.cavity.image_frame[:, 3]

    def clearance(spec, R, o):
        task = spec.sample()
        pick = np.arange(0, task.n, 2)

        def dist(w):
            return nerve_sdf(((np.asarray(w).reshape(-1, 3) - o) @ R) * 1e3) * 1e-3

        tool = spec.tool
        centres, axes = task.p[pick], task.R[pick, :, 2]
        burr = dist(centres) - tool.burr_radius
        shaft = segment_minimum(dist, centres, axes, tool.burr_radius, tool.shaft_length, 2e-5) - tool.shaft_radius
        return float(np.minimum(burr, shaft).min())

    Rt, ot = typed_placement(doc)
    assert clearance(registered, R, o) >= inflated
    assert clearance(typed, Rt, ot) < inflated


def bad(doc, monkeypatch, tmp_path, capsys):
    import tomli_w

    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(doc))
    capsys.readouterr()
    status = main(["task", str(path), "-o", str(tmp_path / "t.npz")])
    return status, capsys.readouterr().err


def _with(**changes):
    doc = registered_doc(mastoid_doc())
    doc["cavity"]["file"] = str(MASTOID.parent / doc["cavity"]["file"])
    doc["critical"][0]["file"] = str(MASTOID.parent / doc["critical"][0]["file"])
    for key, value in changes.items():
        table, _, field = key.partition("__")
        if value is None:
            doc[table].pop(field)
        else:
            doc[table][field] = value
    return doc


MIRROR = (FIDUCIALS * np.array([-1.0, 1.0, 1.0])).tolist()


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"cavity__origin": [-0.13, 0.0, 0.157]}, "cavity.origin"),
        ({"cavity__rotation": [["y", 1.2]]}, "cavity.rotation"),
        ({"registration__image_points": FIDUCIALS[:2].tolist()}, "registration.image_points"),
        ({"registration__image_points": [[0.0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3], [4, 4, 4]]}, "registration.image_points"),
        ({"registration__image_points": MIRROR}, "registration.robot_points"),
        ({"registration__fle": -1.0}, "registration.fle"),
        ({"registration__fle": None}, "registration.fle"),
        ({"registration__confidence": 1.5}, "registration.confidence"),
        ({"registration__units": "mm"}, "registration.units"),
    ],
)
def test_a_bad_registration_is_refused_in_one_line(changes, field, monkeypatch, tmp_path, capsys):
    status, err = bad(_with(**changes), monkeypatch, tmp_path, capsys)
    assert status == 2, err
    assert err.count("\n") == 1 and err.startswith("robosculpt: error: ") and field in err, err
    assert not (tmp_path / "t.npz").exists()


def test_a_cone_task_has_no_image_to_register():
    doc = tomllib.loads(preset_path("task1").read_text())
    doc["registration"] = registered_doc(mastoid_doc())["registration"]
    with pytest.raises(InvalidInput) as e:
        spec_from_dict(doc)
    assert e.value.field == "[registration]"


def test_a_segmentation_is_placed_by_its_registration_too(tmp_path):
    """kind = "segmentation" (surfaces in LPS): with no noise the registered segment lands where origin/rotation put
    it, its nerve's margin inflated; origin beside [registration] is refused there as well."""
    import nibabel as nib
    import nrrd

    files = MASTOID.parent / "mastoid"
    image = nib.load(str(files / "cavity.nii.gz"))  # the preset's label map, as a 2-layer .seg.nrrd (LPS)
    labels, affine = np.asarray(image.dataobj), np.asarray(image.affine, dtype=float)
    data = np.zeros((2, *labels.shape), np.uint8)
    data[0] = labels == 1
    data[1, 100:103, 10:13, 10:13] = 1  # a nerve block beside the cavity
    header = {
        "space": "LPS",
        "space directions": np.vstack([[np.nan] * 3, affine[:3, :3].T]),
        "kinds": ["list", "domain", "domain", "domain"],
        "space origin": affine[:3, 3],
    }
    for n, name in enumerate(("mastoid", "facial_nerve")):
        header |= {f"Segment{n}_Name": name, f"Segment{n}_LabelValue": "1", f"Segment{n}_Layer": str(n)}
    path = tmp_path / "case.seg.nrrd"
    nrrd.write(str(path), data, header)
    doc = mastoid_doc()
    doc["cavity"] = {k: v for k, v in doc["cavity"].items() if k not in ("file", "units")}
    doc["cavity"] |= {"kind": "segmentation", "file": str(path), "segment": "mastoid"}
    doc["critical"] = [{"segment": "facial_nerve", "margin": 0.0004}]
    typed = spec_from_dict(doc, "seg").cavity
    registered = spec_from_dict(registered_doc(doc), "seg").cavity
    assert np.abs(typed.vertices - registered.vertices).max() < 1e-9
    assert np.abs(typed.critical[0].vertices - registered.critical[0].vertices).max() < 1e-9
    m = registered.registration.record.margins[0]
    assert registered.critical[0].margin == pytest.approx(0.0004 + m.k * fitzpatrick_tre(FIDUCIALS, 2e-4, m.nearest_point))
    assert registered.arrays()[schema.SEGMENT_NAMES].tolist() == ["mastoid", "facial_nerve"]
    both = registered_doc(doc)
    both["cavity"]["origin"] = doc["cavity"]["origin"]
    with pytest.raises(InvalidInput) as e:
        spec_from_dict(both, "seg")
    assert e.value.field == "cavity.origin"
