"""docs/FORMATS.md's generated tables are those the declarations give (scripts/gen_formats.py; issue 22).

Two kinds of block: ``<!-- keys: NAME -->`` (a typed input table's keys) and ``<!-- arrays: KIND -->`` (a result
kind's arrays). The committed file must be what the generator writes; a hand-edited row is put back.
"""

import importlib.util
import subprocess
import sys
from pathlib import Path
from typing import Annotated

import pytest

from robosculpt import schema
from robosculpt._tables import Meta, Table

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "FORMATS.md"


def _gen():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("gen_formats", ROOT / "scripts" / "gen_formats.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_formats_md_is_not_stale() -> None:
    text = DOC.read_text()
    assert _gen().render(text) == text, "docs/FORMATS.md is stale: run python scripts/gen_formats.py"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "gen_formats.py"), "--check"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_every_kind_has_its_array_table() -> None:
    text = DOC.read_text()
    for name in ("letters", "provenance", *(k.name for k in schema.KINDS)):
        assert f"<!-- arrays: {name} -->" in text, name
    for kind in schema.KINDS:  # each declared array is a row of its kind's table, its shape and dtype beside it
        block = text.split(f"<!-- arrays: {kind.name} -->")[1].split("<!-- /arrays -->")[0]
        for a in kind.arrays:
            if a not in schema.kinds.PROVENANCE_ARRAYS:
                row = (
                    f"| `{a.name.replace('{}', '*')}` | {f'({a.shape})' if a.shape else 'scalar'} | {a.unit or '-'} | {a.dtype} |"
                )
                assert row in block, (kind.name, row)


def test_a_hand_edited_array_row_is_stale() -> None:
    text = DOC.read_text()
    edited = text.replace("| `err_pos` | (n,3) | m | f8 |", "| `err_pos` | (n,4) | mm | f8 |", 1)
    assert edited != text
    assert _gen().render(edited) == text  # the generator puts the declaration back


class _Demo(Table):
    """A typed table declared here, to check the keys blocks beside the arrays blocks."""

    depth: Annotated[float, Meta(gt=0, description="how deep (m)")] = 0.01


def test_a_keys_block_is_regenerated_from_its_table(monkeypatch: pytest.MonkeyPatch) -> None:
    gen = _gen()
    monkeypatch.setitem(gen.TABLES, "demo", f"{__name__}:_Demo")
    stale = "<!-- keys: demo -->\n| a stale row |\n<!-- /keys -->\n<!-- arrays: placement -->\nstale\n<!-- /arrays -->"
    fresh = gen.render(stale)
    assert "depth" in fresh and "how deep (m)" in fresh and "a stale row" not in fresh
    assert "| `labels` | (l) | - | U |" in fresh and "\nstale\n" not in fresh
    assert gen.render(fresh) == fresh
    with pytest.raises(SystemExit, match="no kind 'nothing'"):
        gen.render("<!-- arrays: nothing -->\n<!-- /arrays -->")


def test_every_declared_table_is_shown_once() -> None:
    import re

    gen = _gen()
    shown = re.findall(r"<!-- keys: ([\w.-]+) -->", DOC.read_text())
    assert sorted(shown) == sorted(gen.TABLES) and len(shown) == len(set(shown))


def test_a_hand_edited_key_row_is_stale() -> None:
    text = DOC.read_text()
    edited = text.replace("| `d` | number (>= -100.0, <= 100.0) | required |", "| `d` | number | required |", 1)
    assert edited != text and _gen().render(edited) == text  # the generator restores the declared row
