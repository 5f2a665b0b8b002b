"""A study's folder: checked before any work; its errors name the argument (``folder``, ``resume``), never a flag."""

from __future__ import annotations

from pathlib import Path

import pytest
from oracles.study import write_study

from robosculpt.analysis.study.folder import StudyFolder
from robosculpt.analysis.study.study import Study
from robosculpt.errors import InvalidInput


@pytest.fixture
def study(tmp_path: Path) -> Study:
    return Study.load(write_study(tmp_path))


def _error(make: object) -> InvalidInput:
    with pytest.raises(InvalidInput) as err:
        make()  # type: ignore[operator]
    return err.value


def test_the_folder_errors_name_the_argument_not_the_option(tmp_path: Path, study: Study) -> None:
    nothing = _error(lambda: StudyFolder(tmp_path / "none", study, resume=True))
    assert (nothing.field, nothing.message) == ("resume", "nothing to resume")
    StudyFolder(tmp_path / "out", study).start()
    taken = _error(lambda: StudyFolder(tmp_path / "out", study))
    assert taken.field == "folder" and taken.expected == "`resume` or a new folder"
    (tmp_path / "out" / "inputs.json").write_text("[1, 2]")
    garbled = _error(lambda: StudyFolder(tmp_path / "out", study, resume=True))
    assert garbled.field == "resume" and "inputs.json" in garbled.message
    (tmp_path / "out" / "evaluations.csv").write_bytes(b"index\n\xff\n")
    (tmp_path / "out" / "inputs.json").write_text(__import__("json").dumps(study.inputs()))
    binary = _error(lambda: StudyFolder(tmp_path / "out", study, resume=True))
    assert binary.field == "resume" and "UTF-8" in binary.message
    for error in (nothing, taken, garbled, binary):
        assert "--" not in str(error), error
