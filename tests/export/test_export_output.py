"""An export is never half-written: a writer that fails (or is interrupted) midway leaves no output and no
temporary, and an existing output replaced with force survives a failed replacement untouched."""

import pytest

from robosculpt.errors import InvalidInput
from robosculpt.export import staged_output


def write_half(staged, exc):
    staged.mkdir()
    (staged / "half.mcap").write_bytes(b"\0" * 1000)
    raise exc


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_a_failed_write_leaves_nothing(tmp_path, exc):
    target = tmp_path / "bag"
    with pytest.raises(type(exc)), staged_output(target, force=False) as staged:
        write_half(staged, exc)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_a_failed_replacement_keeps_the_old_output(tmp_path, exc):
    target = tmp_path / "run.csv"
    target.write_text("old\n")
    with pytest.raises(type(exc)), staged_output(target, force=True) as staged:
        staged.write_text("new, but only half")
        raise exc
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["run.csv"]


def test_a_file_replaced_by_a_folder_and_back(tmp_path):
    target = tmp_path / "out"
    target.write_text("a file")
    with staged_output(target, force=True) as staged:
        staged.mkdir()
        (staged / "metadata.yaml").write_text("x")
    assert target.is_dir() and [p.name for p in target.iterdir()] == ["metadata.yaml"]
    with staged_output(target, force=True) as staged:
        staged.write_text("a file again")
    assert target.read_text() == "a file again" and [p.name for p in tmp_path.iterdir()] == ["out"]


def test_no_overwrite_without_force_and_no_missing_folder(tmp_path):
    (tmp_path / "x").write_text("mine")
    with pytest.raises(InvalidInput, match="the output exists"), staged_output(tmp_path / "x", force=False):
        pass
    with pytest.raises(InvalidInput, match="output folder does not exist"), staged_output(tmp_path / "no" / "x", force=False):
        pass
    assert (tmp_path / "x").read_text() == "mine"
