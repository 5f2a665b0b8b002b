"""Each result kind declared once: arrays made from a declaration pass the writer's check, are written, read back
by np.load as declared, and pass the reader's validation; a file that departs from its declaration is refused with
one line naming the file, the array, the value found and what is declared."""

from pathlib import Path

import numpy as np
import pytest

from robosculpt import schema
from robosculpt.errors import InvalidInput
from robosculpt.io import load_npz
from robosculpt.schema.declare import Array

#: A size for each letter (distinct, so that a letter bound to the wrong array shows).
SIZES = {"n": 9, "m": 11, "j": 7, "s": 6, "k": 13, "c": 5, "d": 9, "v": 8, "f": 12, "cv": 4, "cf": 3, "cs": 2, "l": 2, "ti": 9}
SIZES |= {"gx": 2, "gy": 3, "gz": 4, "pd": 1, "sv": 3, "y": 3, "rv": 5, "rf": 6, "ev": 7, "ef": 10, "sg": 3, "hv": 14, "hf": 15}


def _array(a: Array, rng: np.random.Generator) -> np.ndarray:
    shape = tuple(d if isinstance(d, int) else SIZES[d] for d in a.dims)
    if a.dtype == "U":
        return np.full(shape, "text")
    if a.dtype == "b1":
        return rng.random(shape) < 0.5
    if a.dtype == "i8":
        return rng.integers(0, 5, shape, dtype=np.int64)
    values = rng.standard_normal(shape)
    return np.cumsum(np.abs(values)) + 1.0 if a.name == schema.T else values  # times increase


def _file(kind: schema.Kind, seed: int = 0) -> dict[str, np.ndarray]:
    """Every array ``kind`` declares (one member of each family), the borrowed ones too, as a writer would."""
    rng = np.random.default_rng(seed)
    out: dict[str, np.ndarray] = {}
    for a in kind.arrays + kind.borrowed:
        name = a.name.format("0")
        if name in out:  # the run's own alpha: the task's is then task_alpha
            name = kind.prefix + name
        out[name] = _array(a, rng)
    out[schema.KIND] = np.array(kind.name)
    return out


@pytest.mark.parametrize("kind", schema.KINDS, ids=lambda k: k.name)
def test_declaration_writer_reader_round_trip(kind: schema.Kind, tmp_path: Path) -> None:
    arrays = _file(kind)
    assert schema.check_written(arrays) is kind
    path = schema.save(tmp_path / f"{kind.name}.npz", arrays)
    with np.load(path, allow_pickle=False) as z:  # what any numpy reads, not only our reader
        back = {k: z[k] for k in z.files}
    assert list(back) == list(arrays)
    for name, value in arrays.items():
        assert back[name].dtype == value.dtype and np.array_equal(back[name], value), name
    declared = kind.declared(back)
    for name, value in back.items():  # each as declared: its dtype and its letters' sizes
        a = declared[name]
        want = tuple(d if isinstance(d, int) else SIZES[d] for d in a.dims)
        assert value.shape == want, name
        assert value.dtype.kind == {"f8": "f", "i8": "i", "b1": "b", "U": "U"}[a.dtype], name
    assert schema.validate(load_npz(path), str(path)) is kind


def test_a_real_task_is_what_its_kind_declares(tmp_path: Path) -> None:
    from robosculpt.task import load_spec

    arrays = load_spec("task1").with_rate(5).sample().arrays()
    assert schema.check_written(arrays) is schema.TASK
    assert schema.validate(load_npz(schema.save(tmp_path / "t.npz", arrays))) is schema.TASK


def _one_line(exc: pytest.ExceptionInfo[InvalidInput]) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_a_missing_declared_array_is_refused() -> None:
    run = _file(schema.RUN)
    del run[schema.ERR_POS]
    with pytest.raises(InvalidInput) as exc:
        schema.validate(run, "r.npz")
    text = _one_line(exc)
    assert text.startswith("r.npz: not a run file: it lacks arrays (got ['err_pos']") and "expected t, q, qdot, err_pos" in text


@pytest.mark.parametrize(
    ("name", "shape", "expected"),
    [
        (schema.P, (11, 4), "(11, 3) (m,3)"),  # a fixed size
        (schema.QDOT, (9, 6), "(9, 7) (n,j)"),  # j bound by q
        (schema.ERR_ORI, (8, 3), "(9, 3) (n,3)"),  # n bound by t
        (schema.CONE_DIMS, (5, 1), "(5,) (5)"),  # the number of dimensions
    ],
)
def test_a_wrong_shape_is_refused_naming_the_array_and_the_declared_letters(
    name: str, shape: tuple[int, ...], expected: str
) -> None:
    run = _file(schema.RUN)
    run[name] = np.zeros(shape)
    with pytest.raises(InvalidInput) as exc:
        schema.validate(run, "r.npz")
    assert _one_line(exc) == f"r.npz: {name}: array has the wrong shape (got {shape!r}, expected {expected})"


@pytest.mark.parametrize(
    ("kind", "name", "value", "message"),
    [
        (schema.RUN, schema.DLS_ACTIVE, np.zeros(9), "array is not boolean (got 'float64', expected booleans (b1))"),
        (schema.TASK, schema.LAYER, np.zeros(9), "array is not integer (got 'float64', expected integers (i8))"),
        (schema.TASK, schema.THETA, np.full(9, "x"), "array is not numeric (got '<U1', expected numbers (f8))"),
        (schema.PLACEMENT, schema.LABELS, np.arange(2.0), "array is not text (got 'float64', expected text (U))"),
    ],
)
def test_a_wrong_dtype_is_refused(kind: schema.Kind, name: str, value: np.ndarray, message: str) -> None:
    data = _file(kind) | {name: value}
    with pytest.raises(InvalidInput) as exc:
        schema.validate(data, "f.npz")
    assert _one_line(exc) == f"f.npz: {name}: {message}"


def test_integers_are_numbers_on_reading() -> None:
    """Another planner's trajectory with integer times reads (as before the declarations)."""
    traj = {schema.KIND: np.array("trajectory"), schema.T: np.arange(4), schema.Q: np.zeros((4, 7), dtype=np.int64)}
    assert schema.validate(traj) is schema.TRAJECTORY


def test_the_task_prefix_moves_a_borrowed_array() -> None:
    """A constrained run's alpha is its own (one per kept step, n); the task's is task_alpha (one per task sample, m)."""
    run = _file(schema.RUN)
    assert run[schema.SPEED_SCALE].shape == (9,) and run[schema.TASK_PREFIX + schema.ALPHA].shape == (11,)
    schema.validate(run)
    swapped = run | {schema.SPEED_SCALE: run[schema.TASK_PREFIX + schema.ALPHA]}
    with pytest.raises(InvalidInput, match=r"alpha: array has the wrong shape \(got \(11,\), expected \(9,\) \(n\)\)"):
        schema.validate(swapped)
    plain = {k: v for k, v in run.items() if k != schema.TASK_PREFIX + schema.ALPHA} | {schema.ALPHA: np.zeros(11)}
    schema.validate(plain)  # without task_alpha, alpha is the task's (m)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"extra_array": np.zeros(3)}, "extra_array: array not declared by the run kind"),
        ({schema.Q: np.zeros((9, 7), dtype=np.float32)}, "q: array of another dtype than declared (got 'float32', declared f8)"),
        ({schema.ACTIVE: np.zeros(9, dtype=np.int32)}, "active: array of another dtype than declared (got 'int32', declared i8)"),
        ({schema.SIGMA: np.zeros((10, 6))}, "sigma: array has the wrong shape (got (10, 6), declared (9, 6) (n,s))"),
    ],
)
def test_the_writer_writes_only_what_is_declared(change: dict[str, np.ndarray], message: str, tmp_path: Path) -> None:
    with pytest.raises(schema.ResultKindError) as exc:
        schema.save(tmp_path / "r.npz", _file(schema.RUN) | change)
    assert str(exc.value).startswith(message)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_every_array_name_of_the_package_is_declared() -> None:
    """The names the writers use (schema.names' constants) each belong to a kind; no kind declares one twice."""
    from robosculpt.schema import names

    declared = {a.name for k in schema.KINDS for a in k.arrays + k.borrowed}
    constants = {v for k, v in vars(names).items() if k.isupper() and isinstance(v, str)}
    assert constants - declared == {schema.TASK_PREFIX, schema.MIN_DISTANCE_PREFIX}
    for kind in schema.KINDS:
        own = [a.name for a in kind.arrays]
        assert len(own) == len(set(own)), kind.name
