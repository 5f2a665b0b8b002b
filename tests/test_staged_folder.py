"""robosculpt.io.staged_folder: a set of files appears whole or not at all (the report's folder)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from robosculpt.errors import InvalidInput
from robosculpt.io import atomic_write_text, staged_folder


def test_a_new_folder_appears_whole_at_the_end(tmp_path):
    target = tmp_path / "report"
    with staged_folder(target) as staging:
        atomic_write_text(staging / "run.txt", "run")
        (staging / "figures").mkdir()
        atomic_write_text(staging / "figures" / "a.png", "png")
        assert not target.exists()  # nothing visible before the end
        atomic_write_text(staging / "index.html", "index")
    assert sorted(p.relative_to(target).as_posix() for p in target.rglob("*")) == [
        "figures",
        "figures/a.png",
        "index.html",
        "run.txt",
    ]
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


@pytest.mark.parametrize("stop", [RuntimeError, KeyboardInterrupt])
def test_an_error_or_an_interrupt_leaves_the_folder_as_it_was(tmp_path, stop):
    target = tmp_path / "report"
    target.mkdir()
    atomic_write_text(target / "index.html", "old")
    with pytest.raises(stop), staged_folder(target) as staging:
        atomic_write_text(staging / "index.html", "new")
        raise stop
    assert (target / "index.html").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no staged folder left


def test_into_an_existing_folder_the_report_files_are_replaced_and_others_kept(tmp_path):
    target = tmp_path / "report"
    (target / "figures").mkdir(parents=True)
    atomic_write_text(target / "index.html", "old")
    atomic_write_text(target / "notes.txt", "the user's")
    atomic_write_text(target / "figures" / "a.png", "old png")
    with staged_folder(target) as staging:
        (staging / "figures").mkdir()
        atomic_write_text(staging / "figures" / "a.png", "new png")
        atomic_write_text(staging / "index.html", "new")
    assert (target / "index.html").read_text() == "new" and (target / "figures" / "a.png").read_text() == "new png"
    assert (target / "notes.txt").read_text() == "the user's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_a_killed_writers_staged_folder_is_removed_by_the_next(tmp_path):
    code = (
        "import os, sys\nfrom robosculpt.io import staged_folder\n"
        "with staged_folder(sys.argv[1]) as s:\n    open(os.path.join(s, 'x'), 'w').write('x')\n    os._exit(9)\n"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path / "report")], check=False)
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(".report.") and left[0].endswith(".tmp")
    with staged_folder(tmp_path / "report") as staging:
        atomic_write_text(staging / "index.html", "index")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_a_file_in_the_way_is_refused(tmp_path):
    (tmp_path / "report").write_text("a file")
    with pytest.raises(InvalidInput, match="is a file"), staged_folder(tmp_path / "report"):
        pass
    assert os.listdir(tmp_path) == ["report"]
