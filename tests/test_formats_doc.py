"""docs/FORMATS.md's key tables are generated from the typed tables that declare them: a stale file fails."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "gen_formats.py"


@pytest.fixture(scope="module")
def gen():
    spec = importlib.util.spec_from_file_location("gen_formats", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_formats_is_what_the_schemas_generate(gen):
    text = gen.DOC.read_text()
    assert gen.render(text) == text, "docs/FORMATS.md is stale: run python scripts/gen_formats.py"


def test_every_declared_table_is_shown_once(gen):
    shown = re.findall(r"<!-- keys: ([\w.-]+) -->", gen.DOC.read_text())
    assert sorted(shown) == sorted(gen.TABLES) and len(shown) == len(set(shown))


def test_a_changed_table_is_seen(gen):
    text = gen.DOC.read_text()
    edited = text.replace("| `d` | number (>= -100.0, <= 100.0) | required |", "| `d` | number | required |", 1)
    assert edited != text and gen.render(edited) == text  # the generator restores the declared row
    assert gen.main(["--check"]) == 0
