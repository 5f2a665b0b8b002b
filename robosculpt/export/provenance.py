"""What every export records of its run: the robot, the run's settings and versions, and the images when recorded.

:func:`provenance` is one JSON-able dictionary, written whole by each format (the CSV's comment header, the
bag's custom metadata and its ``/robosculpt/provenance`` topic, the Slicer folder's ``provenance.json``):

* ``run``: the run file's name and sha256, the task's name, its integrator, gains, step time and q0;
* ``robot``: the robot the trajectory was judged with (source, URDF sha256, tool frame, joints and their types,
  base link) and the run's own record (source, sha256, tool frame, version), and whether they differ;
* ``versions``: robosculpt's version that wrote the run, its numerical stack, and the version that exported it;
* ``images``: every array of the run whose name starts with one of :data:`IMAGE_PREFIXES` (the input images'
  sha256 and files, segment names, the registration's fiducials, FRE and TRE, the image frame), as recorded,
  or an empty table for a run that records none (a cone task, a mesh task placed by hand).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import schema
from .run import ExportRun, file_sha256

__all__ = ["provenance", "IMAGE_PREFIXES", "SETTINGS"]

#: Name prefixes of the arrays that describe the images a run was planned on (issue 24's images, segments,
#: registration): recorded when present, whatever the writer names them within these families.
IMAGE_PREFIXES = ("image_", "segment", "registration_", "fiducial", "fre", "tre_", "patient_file", "patient_segment")
#: The run's settings recorded as they are.
SETTINGS = (schema.TASK_NAME, schema.INTEGRATOR, schema.GAINS, schema.Q0, schema.TOOL_DIMS)


def _json(a: Any) -> Any:
    """An array (or scalar) as JSON: lists of Python numbers and strings, floats as repr round-trips them."""
    arr = np.asarray(a)
    if arr.dtype.kind in "US":
        return arr.tolist() if arr.ndim else str(arr)
    if arr.dtype.kind == "b":
        return arr.tolist()
    if arr.dtype.kind in "iu":
        return arr.astype(np.int64).tolist()
    return arr.astype(np.float64).tolist()


def provenance(run: ExportRun, export_format: str) -> dict[str, Any]:
    """The provenance of an export of ``run`` in ``export_format`` (module docstring)."""
    from .._version import __version__
    from ..model.provenance import RobotRecord

    data = run.data
    robot = run.robot
    record = RobotRecord.from_arrays(data, run.source)
    recorded = None
    if record is not None:
        recorded = {
            "source": record.source,
            "sha256": record.sha256,
            "tool_frame": record.tool_frame,
            "robosculpt_version": record.version,
        }
    kinds = ["prismatic" if p else "revolute" for p in run.prismatic]
    return {
        "format": export_format,
        "run": {
            "file": str(run.source),
            "sha256": file_sha256(run.source),
            "samples": len(run.t),
            "duration_s": float(run.t[-1] - run.t[0]),
            "settings": {name: _json(data[name]) for name in SETTINGS if name in data},
        },
        "robot": {
            "source": str(robot.source),
            "sha256": robot.sha256,
            "tool_frame": robot.tool_frame,
            "base_link": run.base_link,
            "joints": list(run.joint_names),
            "joint_types": kinds,
            "recorded": recorded,
            "overridden": recorded is not None
            and (recorded["sha256"], recorded["tool_frame"]) != (robot.sha256, robot.tool_frame),
        },
        "versions": {
            "run_robosculpt": str(data[schema.VERSION]) if schema.VERSION in data else None,
            "run_software": _json(data[schema.SOFTWARE_VERSIONS]) if schema.SOFTWARE_VERSIONS in data else [],
            "exported_by": f"robosculpt {__version__}",
        },
        "images": {name: _json(data[name]) for name in sorted(data) if name.startswith(IMAGE_PREFIXES)},
    }
