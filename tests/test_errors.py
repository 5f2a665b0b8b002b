"""The error hierarchy: one line carrying field, value, expected and time; renaming a field keeps the rest."""

from __future__ import annotations

import pytest

from robosculpt.cli._common import flags
from robosculpt.errors import ConstraintError, InvalidInput, RobosculptError


def test_invalid_input_is_a_value_error_and_renders_its_context():
    exc = InvalidInput("must be positive", field="rate", value=-1.0, expected="> 0")
    assert isinstance(exc, ValueError) and isinstance(exc, RobosculptError)
    assert str(exc) == "rate: must be positive (got -1.0, expected > 0)"


def test_named_keeps_kind_and_context():
    exc = ConstraintError("no step exists", field="lock", value="joint9", time=1.25, index=2500, result=[1, 2])
    flag = exc.named("--lock")
    assert type(flag) is ConstraintError and flag is not exc
    assert str(flag) == "--lock: no step exists (got 'joint9') at t = 1.25 s (sample 2500)"
    assert flag.result == [1, 2] and exc.field == "lock"  # the original is left as it was


def test_flags_renames_only_the_named_arguments():
    with pytest.raises(InvalidInput, match=r"^--scheduler: unreachable \(got 'tcp://x:1'\)$"):
        with flags(scheduler="--scheduler"):
            raise InvalidInput("unreachable", field="scheduler", value="tcp://x:1")
    with pytest.raises(InvalidInput, match=r"^ik.scheduler: unknown key$"):  # a file's key is not the flag
        with flags(scheduler="--scheduler"):
            raise InvalidInput("unknown key", field="ik.scheduler")


def test_named_leaves_the_original_when_exceptions_reduce_otherwise():
    """distributed installs tblib's reduction on exception classes, which shares ``__dict__`` through copy.copy:
    renaming must still leave the original untouched (it did not, in the CI's full run)."""
    tblib = pytest.importorskip("tblib.pickling_support")

    class Reduced(ConstraintError):
        pass

    tblib.install(Reduced)
    exc = Reduced("no step exists", field="lock", value="joint9")
    flag = exc.named("--lock")
    assert (exc.field, flag.field) == ("lock", "--lock") and type(flag) is Reduced
    assert str(exc) == "lock: no step exists (got 'joint9')"
