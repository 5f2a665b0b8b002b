"""The README's Python API snippet runs as written, and its Layout section names every module."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import robosculpt

ROOT = Path(robosculpt.__file__).resolve().parent.parent
README = ROOT / "README.md"
PACKAGE = Path(robosculpt.__file__).resolve().parent


def _section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index(f"## {title}")
    end = text.find("\n## ", start + 3)
    return text[start : end if end > 0 else None]


@pytest.mark.slow
@pytest.mark.subprocess
def test_python_api_snippet_runs(tmp_path):
    if not README.is_file():
        pytest.skip("README.md is not beside the installed package")
    code = re.search(r"```python\n(.*?)```", _section("Python API"), re.S).group(1)
    for line in code.splitlines():  # only the subpackages' public exports
        m = re.match(r"from (robosculpt[\w.]*) import (.*)", line.strip())
        if m:
            assert m.group(1).count(".") <= 1, line
            assert all(not n.strip().startswith("_") for n in m.group(2).split(",")), line
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    first = proc.stdout.splitlines()[0].split()
    assert float(first[0]) == pytest.approx(5.726e-06, rel=1e-3)  # Task 1, K = 1 (README's figures table)
    assert "arm_head" in proc.stdout and "http://127.0.0.1:" in proc.stdout


def layout_tree(text: str) -> list[str]:
    """The paths a ``tree``-drawn block names (``├── ik/`` then ``│   ├── qp/`` ...), files and folders, in order."""
    block = re.search(r"```text\n(robosculpt/\n.*?)```", text, re.S).group(1).splitlines()
    stack: list[str] = [block[0].rstrip("/")]
    paths = []
    for line in block[1:]:
        m = re.match(r"((?:[│ ] {3})*)[├└]── (\S+)", line)
        if not m:
            continue
        depth = len(m.group(1)) // 4 + 1
        del stack[depth:]
        name = m.group(2)
        paths.append("/".join([*stack, name.rstrip("/")]) + ("/" if name.endswith("/") else ""))
        if name.endswith("/"):
            stack.append(name.rstrip("/"))
    return paths


def test_layout_reader_reads_a_tree():
    text = "```text\nrobosculpt/\n├── a.py    x\n├── ik/     y\n│   ├── qp/\n│   │   └── run.py  z\n│   └── b.py\n└── c.py\n```"
    assert layout_tree(text) == [
        "robosculpt/a.py",
        "robosculpt/ik/",
        "robosculpt/ik/qp/",
        "robosculpt/ik/qp/run.py",
        "robosculpt/ik/b.py",
        "robosculpt/c.py",
    ]


def test_layout_shows_the_tree_one_line_a_module():
    """Every module of the package on its own line in its folder, and no line for a module that is gone."""
    if not README.is_file():
        pytest.skip("README.md is not beside the installed package")
    shown = [p for p in layout_tree(_section("Layout")) if p.endswith(".py")]
    modules = sorted(f"robosculpt/{p.relative_to(PACKAGE).as_posix()}" for p in PACKAGE.rglob("*.py"))
    assert len(shown) == len(set(shown)), "a module shown twice"
    assert sorted(shown) == modules, f"missing: {sorted(set(modules) - set(shown))}; gone: {sorted(set(shown) - set(modules))}"


def test_tested_versions_pin_every_dependency():
    """requirements/tested.txt, the README's way to reproduce a result exactly, pins one version of every
    dependency pyproject.toml names (the run's and the tests') and of the numerical stack results record."""
    from packaging.requirements import Requirement

    from robosculpt.model.provenance import NUMERICAL_STACK

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    def canonical(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = {canonical(Requirement(r).name) for r in project["dependencies"] + project["optional-dependencies"]["test"]}
    wanted |= set(NUMERICAL_STACK)
    pins = {}
    for line in (ROOT / "requirements" / "tested.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, sep, version = line.partition("==")
            assert sep and version.strip(), line
            pins[canonical(name)] = version.strip()
    missing = sorted(w for w in wanted if w not in pins and not (w == "tomli" and sys.version_info >= (3, 11)))
    assert missing == [], f"requirements/tested.txt pins no version of {missing}"
