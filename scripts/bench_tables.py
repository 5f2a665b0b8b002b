"""Typed-table libraries compared on the DH table file (issue 22: choose by load time and error quality).

For msgspec (the package's choice), pydantic and attrs+cattrs, when installed (``pip install pydantic cattrs``):
the import time of the library in a fresh interpreter (median of 5), the time to validate the default DH table
(median), and the message each gives for a wrong type two levels down. Usage: python scripts/bench_tables.py
"""

from __future__ import annotations

import subprocess
import sys
from statistics import median

from _bench import median_time

from robosculpt._resources import default_table_path
from robosculpt._validate import parse_toml

DEFINE = {
    "msgspec": """
import msgspec
from typing import Literal
class Row(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    type: Literal["revolute", "prismatic"]; d: float; a: float; alpha: float
    name: str | None = None; theta: float = 0.0; lower: float | None = None; upper: float | None = None
    flip: bool = False; continuous: bool = False
class Doc(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    joint: list[Row]; name: str = "robosculpt"; convention: str = "standard"; base: dict = {}; tool: dict = {}
def check(doc):
    return msgspec.convert(doc, Doc, strict=True)
""",
    "pydantic": """
import pydantic
from typing import Literal
class Row(pydantic.BaseModel, extra="forbid", frozen=True, strict=True):
    type: Literal["revolute", "prismatic"]; d: float; a: float; alpha: float
    name: str | None = None; theta: float = 0.0; lower: float | None = None; upper: float | None = None
    flip: bool = False; continuous: bool = False
class Doc(pydantic.BaseModel, extra="forbid", frozen=True, strict=True):
    joint: list[Row]; name: str = "robosculpt"; convention: str = "standard"; base: dict = {}; tool: dict = {}
def check(doc):
    return Doc.model_validate(doc)
""",
    "cattrs": """
import attrs, cattrs
from typing import Literal
@attrs.frozen
class Row:
    type: Literal["revolute", "prismatic"]; d: float; a: float; alpha: float
    name: str | None = None; theta: float = 0.0; lower: float | None = None; upper: float | None = None
    flip: bool = False; continuous: bool = False
@attrs.frozen
class Doc:
    joint: list[Row]; name: str = "robosculpt"; convention: str = "standard"; base: dict = {}; tool: dict = {}
converter = cattrs.Converter(forbid_extra_keys=True)
def check(doc):
    return converter.structure(doc, Doc)
""",
}


def import_ms(module: str) -> float:
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    run = [sys.executable, "-c", code]
    runs = [float(subprocess.run(run, capture_output=True, text=True, check=True).stdout) for _ in range(5)]
    return median(runs) * 1e3


def main() -> None:
    doc = parse_toml(default_table_path().read_text(), "table")
    bad = {**doc, "joint": [dict(doc["joint"][0], d="0.07"), *doc["joint"][1:]]}
    print(f"{'library':10s} {'import (ms)':>12s} {'validate (us)':>14s}  error for joint[0].d = '0.07'")
    for name, source in DEFINE.items():
        try:
            namespace: dict = {"__name__": f"bench_{name}"}
            exec(compile(source, name, "exec", dont_inherit=True), namespace)  # noqa: S102 (its own declarations)
        except ImportError:
            print(f"{name:10s} not installed")
            continue
        check = namespace["check"]
        seconds = median_time(lambda check=check: check(doc), 2000)
        try:
            check(bad)
            message = "accepted"
        except Exception as exc:  # each library's own error type
            message = " ".join(str(exc).split())[:110]
        print(f"{name:10s} {import_ms(name):12.1f} {seconds * 1e6:14.1f}  {message}")


if __name__ == "__main__":
    main()
