"""Regenerate the key and array tables of docs/FORMATS.md from the declarations (issue 22).

Each table of keys in FORMATS.md sits between ``<!-- keys: NAME -->`` and ``<!-- /keys -->``; NAME is a key
of :data:`TABLES`, which names the declaring class. Each table of a result kind's arrays sits between
``<!-- arrays: KIND -->`` and ``<!-- /arrays -->``, generated from :mod:`robosculpt.schema.kinds`
(:func:`~robosculpt.schema.kinds.doc_table`). ``python scripts/gen_formats.py`` rewrites the file;
``--check`` exits 1 when it is stale (tests/test_formats_doc.py runs the check).
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "FORMATS.md"

#: marker name -> "module:Class" of the typed table it documents
TABLES: dict[str, str] = {
    "dh": "robosculpt.model.dh_file:DHFile",
    "dh.placement": "robosculpt.model.dh_file:PlacementTable",
    "dh.joint": "robosculpt.model.dh_file:JointRow",
    "ik": "robosculpt.ik.table:IKTable",
    "study": "robosculpt.analysis.study.file:StudyFile",
    "study.robot": "robosculpt.analysis.study.file:RobotKeys",
    "study.parameter": "robosculpt.analysis.study.file:ParameterKeys",
    "study.task": "robosculpt.analysis.study.file:TaskKeys",
    "study.objective": "robosculpt.analysis.study.file:ObjectiveKeys",
    "study.constraint": "robosculpt.analysis.study.file:ConstraintKeys",
    "study.search": "robosculpt.analysis.study.file:SearchSettings",
    "task": "robosculpt.task.files:TaskFile",
    "cone": "robosculpt.task.cone.tables:ConeTable",
    "path.side_to_side": "robosculpt.task.cone.tables:SideToSideTable",
    "path.up_and_down": "robosculpt.task.cone.tables:UpAndDownTable",
    "path.spiral": "robosculpt.task.cone.tables:SpiralTable",
    "path.raster": "robosculpt.task.cone.tables:RasterTable",
    "orientation": "robosculpt.task.cone.tables:OrientationTable",
    "patient": "robosculpt.task.patient:PatientTable",
    "cavity.mesh": "robosculpt.task.mesh.tables:MeshCavityTable",
    "critical": "robosculpt.task.mesh.tables:CriticalTable",
    "cavity.segmentation": "robosculpt.task.mesh.segments:SegmentationCavityTable",
    "critical.segmentation": "robosculpt.task.mesh.segments:SegmentCriticalTable",
    "tool.mesh": "robosculpt.task.mesh.tool:ToolTable",
    "path.layers": "robosculpt.task.mesh.tables:LayersPathTable",
    "orientation.layers": "robosculpt.task.mesh.tables:AxisSearchTable",
    "registration": "robosculpt.task.registration.table:RegistrationTable",
}

_BLOCK = re.compile(r"(<!-- keys: (?P<name>[\w.-]+) -->\n)(?P<body>(?:(?!<!-- ).*\n)*?)(<!-- /keys -->)")
_ARRAYS = re.compile(r"(<!-- arrays: (?P<name>[\w.-]+) -->\n)(?P<body>.*?)(<!-- /arrays -->)", re.S)


def render(text: str) -> str:
    """``text`` with every marked block replaced by the table its marker names."""
    from robosculpt._tables import key_table
    from robosculpt.schema.kinds import doc_table

    def table(match: re.Match[str]) -> str:
        module, _, name = TABLES[match["name"]].partition(":")
        return match.group(1) + key_table(getattr(importlib.import_module(module), name)) + "\n" + match.group(4)

    def arrays(match: re.Match[str]) -> str:
        try:
            body = doc_table(match["name"])
        except KeyError as exc:
            raise SystemExit(f"gen_formats: {exc.args[0]}") from None
        return match.group(1) + body + "\n" + match.group(4)

    unknown = sorted({m["name"] for m in _BLOCK.finditer(text)} - set(TABLES))
    if unknown:
        raise SystemExit(f"gen_formats: unknown marker(s) {unknown}; known: {sorted(TABLES)}")
    return _ARRAYS.sub(arrays, _BLOCK.sub(table, text))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if FORMATS.md is stale, writing nothing")
    args = parser.parse_args(argv)
    text = DOC.read_text()
    new = render(text)
    if args.check:
        if new != text:
            print("docs/FORMATS.md is stale: run python scripts/gen_formats.py", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
