"""``view`` only draws results: no module of it reaches, at run time, a module that runs the IK or an analysis.

The graph is read with ast from the source (nothing of view is imported to build it); every import
counts, inside functions too; imports under ``if TYPE_CHECKING:`` never run and are left out (a result's
type in a signature is fine). The runners are found by what they define (``run_spec``, ``solve``,
``collision_report``, ...), so the check follows them wherever they move. The front-ends, the report and
the studio, do reach them: that is what the check sees when it looks at them.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import robosculpt
import robosculpt.analysis as analysis
import robosculpt.ik as ik

PKG = Path(robosculpt.__file__).resolve().parent
MODULES = {
    ".".join(p.relative_to(PKG.parent).with_suffix("").parts).removesuffix(".__init__"): p
    for p in sorted(PKG.rglob("*.py"))
    if "__pycache__" not in p.parts
}

#: What runs the IK or an analysis (the modules defining them are the runners).
RUNNERS = (
    ik.run_spec,
    ik.solve,
    ik.solve_thesis,
    ik.solve_accurate,
    ik.solve_constrained,
    ik.OnlineIK,
    ik.initial_configuration,
    analysis.collision_report,
    analysis.sample_workspace,
    analysis.run_placement,
    analysis.run_study,
)


def _runtime_imports(name: str) -> set[str]:
    """The package's modules that ``name`` imports when it runs (TYPE_CHECKING blocks left out)."""
    path = MODULES[name]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            skipped |= {id(n) for child in node.body for n in ast.walk(child)}
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()

    def add(dotted: str) -> None:
        parts = dotted.split(".")
        for n in range(len(parts), 0, -1):  # the innermost module of the dotted name
            if ".".join(parts[:n]) in MODULES:
                out.add(".".join(parts[:n]))
                return

    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            for alias in node.names:
                add(f"{base}.{alias.name}")
    out.discard(name)
    return out


GRAPH = {name: _runtime_imports(name) for name in MODULES}


def _path_to(start: str, targets: set[str]) -> list[str] | None:
    """A chain of runtime imports from ``start`` to one of ``targets``, or None."""
    prev: dict[str, str] = {}
    todo, seen = [start], {start}
    while todo:
        v = todo.pop(0)
        if v in targets:
            chain = [v]
            while chain[-1] != start:
                chain.append(prev[chain[-1]])
            return chain[::-1]
        for w in sorted(GRAPH[v] - seen):
            seen.add(w)
            prev[w] = v
            todo.append(w)
    return None


def _runner_modules() -> set[str]:
    found = {f.__module__ for f in RUNNERS}
    assert found <= set(MODULES), found
    return found


def test_view_reaches_no_runner_and_no_analysis():
    runners = _runner_modules() | {m for m in MODULES if m.split(".")[1:2] == ["analysis"]}
    bad = []
    for name in sorted(m for m in MODULES if m.split(".")[1:2] == ["view"]):
        chain = _path_to(name, runners)
        if chain is not None:
            bad.append("  " + " -> ".join(chain))
    assert not bad, "view runs the pipeline:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("front_end", "runner"),
    [
        ("robosculpt.report.write", ik.run_spec),
        ("robosculpt.report.write", analysis.collision_report),
        ("robosculpt.studio.run", ik.run_spec),
    ],
)
def test_the_front_ends_are_what_runs_it(front_end, runner):
    """The check can see a runner: the report and the studio's run reach run_spec and the collision analysis."""
    assert _path_to(front_end, {runner.__module__}) is not None
