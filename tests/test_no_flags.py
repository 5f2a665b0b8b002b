"""Library layers name their fields and arguments in their errors, never a command-line option: only the CLI
knows its flags (``robosculpt.cli._common.flags`` translates ``resume`` to ``--resume``)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import robosculpt
from robosculpt.analysis.executor import check_scheduler_address, open_executor
from robosculpt.errors import InvalidInput

PACKAGE = Path(robosculpt.__file__).resolve().parent
#: Command lines the package itself starts (a child process's own argv), not the user's flags.
OWN_ARGV = {"view/_meshcat_bridge.py": {"--legend"}}


def _library_modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.relative_to(PACKAGE).parts[0] != "cli")


def _flag_fields(path: Path) -> list[str]:
    """Every ``field=`` (or a field argument's default) of ``path`` that is a string literal starting with ``--``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        values: list[ast.expr] = []
        if isinstance(node, ast.Call):
            values += [k.value for k in node.keywords if k.arg == "field"]
            values += [a for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]
        elif isinstance(node, ast.arguments):
            values += [d for d in node.defaults + node.kw_defaults if d is not None]
        own = OWN_ARGV.get(path.relative_to(PACKAGE).as_posix(), set())
        found += [
            f"{path.name}:{v.lineno}: {v.value}"
            for v in values
            if isinstance(v, ast.Constant) and re.fullmatch(r"--[a-z][\w-]*", str(v.value)) and v.value not in own
        ]
    return found


def test_the_reader_finds_a_flag_in_a_field() -> None:
    sample = PACKAGE / "cli" / "optimize.py"  # the CLI names its flags: the reader must see them there
    assert any("--output" in f for f in _flag_fields(sample))


def test_no_library_module_names_a_flag() -> None:
    assert len(_library_modules()) > 100  # every subpackage but cli, the root's modules too
    assert [f for p in _library_modules() for f in _flag_fields(p)] == []


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: check_scheduler_address("127.0.0.1"), "scheduler"),
        (lambda: open_executor("tcp://127.0.0.1:1", 2), "workers"),
        (lambda: open_executor(None, 0), "workers"),
    ],
)
def test_the_executors_errors_name_their_argument(call: object, field: str) -> None:
    with pytest.raises(InvalidInput) as err:
        call()  # type: ignore[operator]
    assert err.value.field == field and "--" not in str(err.value), err.value
