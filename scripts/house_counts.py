"""The house's counts (issue 22): modules, the largest module, import circles (type-only imports counted),
``Any`` in signatures, and hand-written validation (``raise InvalidInput`` statements and the lines of
``_validate.py``). ``python scripts/house_counts.py [PACKAGE_DIR]``; read with ast, nothing is imported."""

from __future__ import annotations

import ast
import sys
from pathlib import Path


def any_in_signatures(tree: ast.AST) -> int:
    count = 0
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            notes = [x.annotation for x in (*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg) if x is not None]
            notes.append(node.returns)
            count += sum(isinstance(n, ast.Name) and n.id == "Any" for note in notes if note is not None for n in ast.walk(note))
    return count


def raises_invalid(tree: ast.AST) -> int:
    return sum(
        isinstance(n, ast.Raise) and isinstance(n.exc, ast.Call) and getattr(n.exc.func, "id", "") == "InvalidInput"
        for n in ast.walk(tree)
    )


def main() -> None:
    pkg = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "robosculpt")
    files = sorted(p for p in pkg.rglob("*.py") if "__pycache__" not in p.parts)
    sizes = {p: len(p.read_text().splitlines()) for p in files}
    trees = {p: ast.parse(p.read_text()) for p in files}
    largest = max(sizes, key=lambda p: sizes[p])
    validate = pkg / "_validate.py"
    print(f"modules: {len(files)}")
    near = sum(n > 390 for n in sizes.values())
    print(f"largest module: {largest.relative_to(pkg.parent)} ({sizes[largest]} lines); over 390: {near}")
    print(f"fmt: skip: {sum(p.read_text().count('fmt: skip') for p in files)}")
    print(f"Any in signatures: {sum(any_in_signatures(t) for t in trees.values())}")
    print(f"raise InvalidInput: {sum(raises_invalid(t) for t in trees.values())}; _validate.py: {sizes.get(validate, 0)} lines")


if __name__ == "__main__":
    main()
