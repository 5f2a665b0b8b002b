"""The package's shape: its import graph, read with ast from the source (nothing is imported).

Every ``import`` and ``from ... import`` anywhere in a module counts, inside functions too;
relative imports are resolved; ``from pkg import name`` is an edge to ``pkg.name`` when that
is a module, else to ``pkg`` (its ``__init__``). Implicit imports of parent packages are not
edges. Imports under ``if TYPE_CHECKING:`` never run, but a circle of types is still a circle of
concepts: they count for every rule (circles, layering, private names, meshcat / matplotlib), except
that what they reach is not loaded by ``import robosculpt``.

Rules:

* no import circle, type-only imports counted;
* no arrow up: nothing inside the package imports the facade (``robosculpt/__init__.py``) or the
  launcher (the version lives in ``robosculpt/_version.py``, below everything);
* no module over 400 lines;
* no import of a private name (``_x``, dunders excepted) or of a private module (a component
  ``_x``) from another subpackage; ``robosculpt._validate`` and ``robosculpt._resources`` are
  shared helpers, allowed everywhere; within one subpackage private names are fine;
* layering: model imports none of task/ik/analysis/view/cli; task only model; ik only model
  and task; analysis model, task, ik; export model, task, ik, analysis; view model, task, ik, analysis; the front-ends report and
  studio model, task, ik, analysis, export, view; cli all (every subpackage may import the root's modules);
  root modules import no subpackage, except the two at the top: ``robosculpt/__init__.py``'s lazy
  facade and ``robosculpt/__main__.py``, the ``python -m robosculpt`` launcher of the CLI;
* model, task and ik never import meshcat or matplotlib, at any level, nor reach a module that does;
* importing robosculpt, robosculpt.model, robosculpt.task and robosculpt.ik loads neither.
"""

import ast
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

import robosculpt

PKG = Path(robosculpt.__file__).resolve().parent
ROOT_NAME = PKG.name
SUBPACKAGES = ("model", "task", "ik", "analysis", "export", "view", "report", "studio", "cli")
SHARED_PRIVATE = {
    f"{ROOT_NAME}._validate",
    f"{ROOT_NAME}._resources",
    f"{ROOT_NAME}._lazy",
    f"{ROOT_NAME}._signals",
    f"{ROOT_NAME}._tables",
    f"{ROOT_NAME}._version",
}
MAX_LINES = 400
ALLOWED = {
    "model": set(),
    "task": {"model"},
    "ik": {"model", "task"},
    "analysis": {"model", "task", "ik"},
    "export": {"model", "task", "ik", "analysis"},  # results out (CSV, ROS 2, Slicer): beside analysis, below view
    "view": {"model", "task", "ik", "analysis"},
    "report": {"model", "task", "ik", "analysis", "export", "view"},  # the front-ends beside cli
    "studio": {"model", "task", "ik", "analysis", "export", "view"},
    "cli": set(SUBPACKAGES),
}
#: Root modules at the top, allowed to import subpackages (and imported by none): the facade and the CLI's launcher.
LAUNCHERS = {ROOT_NAME, f"{ROOT_NAME}.__main__"}
GUI_LIBRARIES = ("meshcat", "matplotlib")


@dataclass(frozen=True)
class Import:
    importer: str  # module name
    target: str  # module name (inside the package) or the external dotted name
    names: tuple  # names imported from target ("from target import a, b"); () for "import target"
    line: int
    type_checking: bool
    internal: bool


def module_name(path):
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py")) if "__pycache__" not in p.parts}


def is_package(name):
    return MODULES[name].name == "__init__.py"


def owner(name):
    """The subpackage a module belongs to, or "root"."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in SUBPACKAGES else "root"


def innermost_module(dotted):
    """The longest prefix of ``dotted`` that is one of the package's modules (None outside the package)."""
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        cand = ".".join(parts[:n])
        if cand in MODULES:
            return cand
    return None


def type_checking_nodes(tree):
    """ids of the import nodes inside ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``) bodies."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else test.attr if isinstance(test, ast.Attribute) else None
            if name == "TYPE_CHECKING":
                for child in node.body:
                    ids |= {id(n) for n in ast.walk(child) if isinstance(n, (ast.Import, ast.ImportFrom))}
    return ids


def imports_of(name):
    path = MODULES[name]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    tc = type_checking_nodes(tree)
    package = name if is_package(name) else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                inner = innermost_module(alias.name)
                out.append(Import(name, inner or alias.name, (), node.lineno, id(node) in tc, inner is not None))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in MODULES:  # "from pkg import module"
                    out.append(Import(name, sub, (), node.lineno, id(node) in tc, True))
                    continue
                inner = innermost_module(base)
                out.append(Import(name, inner or base, (alias.name,), node.lineno, id(node) in tc, inner is not None))
    return out


IMPORTS = [imp for name in MODULES for imp in imports_of(name)]


def where(imp):
    return f"{MODULES[imp.importer].relative_to(PKG.parent)}:{imp.line}"


def is_private(component):
    return component.startswith("_") and not (component.startswith("__") and component.endswith("__"))


# ---------------------------------------------------------------- the walker itself
def test_graph_reader_sees_the_package():
    """The reader finds every subpackage and the imports it is meant to find."""
    assert f"{ROOT_NAME}.ik._kernels" in MODULES and f"{ROOT_NAME}.cli" in MODULES
    assert {owner(m) for m in MODULES} == set(SUBPACKAGES) | {"root"}
    edges = {(i.importer, i.target) for i in IMPORTS}
    assert (f"{ROOT_NAME}.ik.online", f"{ROOT_NAME}.ik._kernels") in edges  # "from . import _kernels as K"
    assert (f"{ROOT_NAME}.__main__", f"{ROOT_NAME}.cli") in edges  # "from .cli import run": the package, not a module
    # function-level imports are read: the CLI imports its heavy modules inside its commands
    assert any(i.importer.startswith(f"{ROOT_NAME}.cli.") and i.target.startswith(f"{ROOT_NAME}.view.") for i in IMPORTS)
    # TYPE_CHECKING blocks are recognised (the root's facade)
    assert any(i.importer == ROOT_NAME and i.type_checking and owner(i.target) == "ik" for i in IMPORTS)


# ---------------------------------------------------------------- circles
def import_graph(imports):
    """module -> the package's modules it imports, type-only imports included."""
    graph = {m: set() for m in MODULES}
    for i in imports:
        if i.internal and i.target != i.importer:
            graph.setdefault(i.importer, set()).add(i.target)
            graph.setdefault(i.target, set())
    return graph


def find_cycles(graph):
    """One concrete cycle per strongly connected component with a loop (Tarjan, iterative DFS for the path)."""
    index, low, on, stack, sccs = {}, {}, set(), [], []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            sccs.append(comp)

    for v in sorted(graph):
        if v not in index:
            strong(v)
    cycles = []
    for comp in sccs:
        if len(comp) > 1 or comp[0] in graph[comp[0]]:
            cycles.append(shortest_cycle(graph, min(comp), set(comp)))
    return cycles


def shortest_cycle(graph, start, members):
    """start -> ... -> start by breadth-first search inside one strongly connected component."""
    prev, frontier, seen = {}, [start], {start}
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return [*reversed(path), start]
                if w not in seen:
                    seen.add(w)
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"{start} is on no cycle")


def test_cycle_finder_finds_a_planted_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    cycles = find_cycles(graph)
    assert ["a", "b", "c", "a"] in cycles and ["e", "e"] in cycles and len(cycles) == 2


def test_no_import_circle():
    cycles = find_cycles(import_graph(IMPORTS))
    assert not cycles, "import circles (type-only imports count):\n" + "\n".join("  " + " -> ".join(c) for c in cycles)


def test_a_type_only_import_closes_a_circle():
    """The circle rule counts ``if TYPE_CHECKING:`` imports: a planted type-only arrow back is a circle."""
    there = planted("task.beta", "model.alpha", ["Alpha"])
    back = planted("model.alpha", "task.beta", ["Beta"], type_checking=True)
    assert find_cycles(import_graph([there, back])) == [[back.importer, there.importer, back.importer]]
    assert find_cycles(import_graph([there])) == []


def arrows_up(imports):
    return [f"  {where(i)}: {i.importer} imports {i.target}" for i in imports if i.internal and i.target in LAUNCHERS]


def test_no_arrow_up():
    assert arrows_up([planted("model.provenance", "__main__")]) and arrows_up(
        [Import(f"{ROOT_NAME}.cli", ROOT_NAME, ("__version__",), 1, False, True)]
    )
    bad = arrows_up(IMPORTS)
    assert not bad, "imports of the facade or the launcher from inside the package:\n" + "\n".join(bad)


# ---------------------------------------------------------------- size
def test_no_module_over_400_lines():
    long = []
    for path in MODULES.values():
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > MAX_LINES:
            long.append(f"  {path.relative_to(PKG.parent)}: {n} lines")
    assert not long, f"modules over {MAX_LINES} lines:\n" + "\n".join(long)


# ---------------------------------------------------------------- private names
def private_violations(imports):
    bad = []
    for i in imports:
        if not i.internal or i.target in SHARED_PRIVATE or owner(i.target) == owner(i.importer):
            continue
        module_private = any(is_private(c) for c in i.target.split(".")[1:])
        names = [n for n in i.names if is_private(n)]
        if module_private or names:
            what = i.target + (f" ({', '.join(names)})" if names else "")
            bad.append(f"  {where(i)}: {i.importer} imports private {what} of {owner(i.target)}")
    return bad


def test_no_private_imports_across_subpackages():
    bad = private_violations(IMPORTS)
    assert not bad, "private names imported from another subpackage:\n" + "\n".join(bad)


# ---------------------------------------------------------------- layering
def layering_violations(imports):
    bad = []
    for i in imports:
        if not i.internal:
            continue
        src, dst = owner(i.importer), owner(i.target)
        if dst == "root" or dst == src:
            continue
        if src == "root":
            if i.importer in LAUNCHERS:
                continue
            bad.append(f"  {where(i)}: root module {i.importer} imports {i.target} (root modules import no subpackage)")
        elif dst not in ALLOWED[src]:
            allowed = ", ".join(sorted(ALLOWED[src])) or "no other subpackage"
            bad.append(f"  {where(i)}: {i.importer} imports {i.target} ({src} may import {allowed})")
    return bad


def planted(importer, target, names=(), type_checking=False):
    return Import(f"{ROOT_NAME}.{importer}", f"{ROOT_NAME}.{target}", tuple(names), 1, type_checking, True)


def test_rules_catch_planted_offenders():
    """The rules flag what they must and pass what they may."""
    assert len(layering_violations([planted("task.cone.spec", "ik.settings", ["Gains"])])) == 1  # task -> ik
    assert len(layering_violations([planted("model.robot", "task.cone.cavity")])) == 1  # model -> task
    assert len(layering_violations([planted("schema", "model.robot")])) == 1  # root -> subpackage
    assert len(layering_violations([planted("task.cone.spec", "ik.settings", ["Gains"], type_checking=True)])) == 1  # types too
    assert layering_violations([planted("cli.ik", "view.text"), planted("view.plots", "analysis.grid")]) == []
    assert layering_violations([planted("__main__", "cli")]) == []  # the launcher
    assert len(private_violations([planted("cli.ik", "ik._kernels")])) == 1  # a private module of ik
    assert len(private_violations([planted("analysis.placement", "ik.settings", ["_diagonal"])])) == 1
    assert private_violations([planted("ik.online", "ik._kernels")]) == []  # within ik
    assert private_violations([planted("task.cone.spec", "_validate", ["check_keys"])]) == []  # a shared helper
    assert private_violations([planted("cli", "errors", ["__doc__"])]) == []  # dunders are public


def test_layering():
    bad = layering_violations(IMPORTS)
    assert not bad, "layering violated:\n" + "\n".join(bad)


# ---------------------------------------------------------------- no GUI libraries below view
def gui_imports():
    """(module, import) of every direct meshcat / matplotlib import in the package."""
    return [(i.importer, i) for i in IMPORTS if not i.internal and i.target.split(".")[0] in GUI_LIBRARIES]


def test_model_task_ik_never_import_meshcat_or_matplotlib():
    direct = {m for m, _ in gui_imports()}
    assert direct, "the reader found no meshcat / matplotlib import at all (view should have some)"
    graph = {m: set() for m in MODULES}
    for i in IMPORTS:
        if i.internal and i.target != i.importer:
            graph[i.importer].add(i.target)  # static: TYPE_CHECKING included
    bad = []
    for start in sorted(m for m in MODULES if owner(m) in ("model", "task", "ik")):
        prev, todo, seen = {}, [start], {start}
        while todo:
            v = todo.pop()
            if v in direct:
                chain = [v]
                while chain[-1] != start:
                    chain.append(prev[chain[-1]])
                libs = sorted({i.target for m, i in gui_imports() if m == v})
                bad.append(f"  {start}: " + " -> ".join(reversed(chain)) + f" imports {', '.join(libs)}")
                break
            for w in graph[v] - seen:
                seen.add(w)
                prev[w] = v
                todo.append(w)
    assert not bad, "model / task / ik reach meshcat or matplotlib:\n" + "\n".join(bad)


@pytest.mark.subprocess
def test_importing_the_core_loads_no_gui_library(tmp_path):
    code = (
        "import sys, robosculpt, robosculpt.model, robosculpt.task, robosculpt.ik\n"
        "print(robosculpt.__file__)\n"
        "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'meshcat'))))\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PKG.parent), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert Path(lines[0]).resolve() == PKG / "__init__.py"
    loaded = lines[1].split() if len(lines) > 1 else []
    assert not loaded, f"importing the core loaded: {loaded}"


@pytest.mark.parametrize("package", ["view", "analysis", "studio"])
def test_lazy_names_resolve_to_their_modules(package):
    """Every name a lazy package offers (robosculpt._lazy) is the object its module defines, and an unknown one is refused."""
    import importlib

    mod = importlib.import_module(f"{ROOT_NAME}.{package}")
    for name in mod.__all__:
        value = getattr(mod, name)
        source = importlib.import_module(mod._EXPORTS[name], mod.__name__)
        assert value is (source if mod._EXPORTS[name] == f".{name}" else getattr(source, name)), name
        assert name in dir(mod)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        mod.nothing  # noqa: B018
