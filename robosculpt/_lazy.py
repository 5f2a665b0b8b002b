"""Names of a package imported on first use (PEP 562), so that importing one of its modules does not
import them all: ``robosculpt ik`` reads :mod:`robosculpt.view.text` without matplotlib, meshcat
or the scene behind :mod:`robosculpt.view`'s other names."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names live in its modules.

    Args:
        package: The package's ``__name__``.
        exports: name -> the module (relative, ``.plots``) that defines it; a name equal to its
            module's last component is the module itself (``"plots": ".plots"``).

    Returns:
        ``(__getattr__, __dir__)``: a name is imported on first access and kept in the package.
    """

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(exports[name], package)
        value = module if exports[name] == f".{name}" else getattr(module, name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
