"""What robot a result was computed with: the URDF text, its sha256, the tool frame, the versions.

Every result file (task, run, map, placement) and a report's ``summary.json`` carry a
:class:`RobotRecord` and the versions of the numerical stack that computed it
(:func:`software_versions`). The record's sha256 proves the record intact, not that it is the robot the user means:
commands that judge a result (``collisions``, ``view``) load the robot the user names and compare it with
the record, refusing a file that records another one (:func:`robosculpt.cli._common.robot_for_result`);
they never build the robot from the record, nor read a file it names.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from typing import Any

import numpy as np

from .. import schema
from ..errors import InvalidInput
from .robot import Robot

__all__ = ["RobotRecord", "package_version", "software_versions", "NUMERICAL_STACK"]

#: The distributions whose releases change a result's last bits (SIMD kernels, LAPACK/BLAS builds,
#: the compiled kinematics, the JIT, the QP solver): recorded beside robosculpt's own version.
NUMERICAL_STACK = ("numpy", "scipy", "pin", "coal", "numba", "daqp")


def package_version() -> str:
    """robosculpt's version, as recorded in result files."""
    from .._version import __version__

    return __version__


@cache
def software_versions() -> tuple[str, ...]:
    """``"name version"`` of robosculpt and of each distribution of :data:`NUMERICAL_STACK`
    (``"name absent"`` where it is not installed), as recorded in result files.

    ``requirements/tested.txt`` pins the versions the test suite last ran with: installing it
    reproduces a recorded result to the last bit on the same CPU.
    """
    out = [f"robosculpt {package_version()}"]
    for name in NUMERICAL_STACK:
        try:
            out.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            out.append(f"{name} absent")
    return tuple(out)


@dataclass(frozen=True)
class RobotRecord:
    """The robot of a result.

    Attributes:
        urdf: The URDF text.
        sha256: sha256 of the URDF text (UTF-8).
        tool_frame: The end-effector frame the result used.
        source: Where it was loaded from (path, ``example-robot-data:NAME``, ``<string>``).
        package_dirs: Folders that resolve its mesh paths.
        version: robosculpt's version that wrote the result.
    """

    urdf: str
    sha256: str
    tool_frame: str
    source: str
    package_dirs: tuple[str, ...]
    version: str

    @classmethod
    def of(cls, robot: Robot) -> RobotRecord | None:
        """The record of a loaded robot (None for a robot built from a bare Pinocchio model)."""
        if robot.urdf_text is None:
            return None
        return cls(robot.urdf_text, robot.sha256, robot.tool_frame, str(robot.source), robot.package_dirs, package_version())

    def arrays(self) -> dict[str, np.ndarray]:
        """The provenance arrays of a result file (:mod:`robosculpt.schema`)."""
        return {
            schema.ROBOT_URDF: np.array(self.urdf),
            schema.ROBOT_SHA256: np.array(self.sha256),
            schema.ROBOT_TOOL_FRAME: np.array(self.tool_frame),
            schema.ROBOT_SOURCE: np.array(self.source),
            schema.ROBOT_PACKAGE_DIRS: np.array(list(self.package_dirs), dtype=str),
            schema.VERSION: np.array(self.version),
            schema.SOFTWARE_VERSIONS: np.array(software_versions(), dtype=str),
        }

    def summary(self) -> dict[str, Any]:
        """The record as JSON (``summary.json``)."""
        return {
            "sha256": self.sha256,
            "tool_frame": self.tool_frame,
            "source": self.source,
            "package_dirs": list(self.package_dirs),
            "robosculpt_version": self.version,
            "software_versions": list(software_versions()),
            "urdf": self.urdf,
        }

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any], source: str = "file") -> RobotRecord | None:
        """The record of a result file, None for a file written before provenance existed.

        Raises:
            InvalidInput: the recorded URDF does not match its recorded sha256.
        """
        if schema.ROBOT_URDF not in data:
            return None
        for key in (schema.ROBOT_SHA256, schema.ROBOT_TOOL_FRAME):
            if key not in data:
                raise InvalidInput("the file's robot record is incomplete", field=f"{source}: {key}", expected="present")
        urdf = str(data[schema.ROBOT_URDF])
        sha = str(data[schema.ROBOT_SHA256])
        actual = hashlib.sha256(urdf.encode("utf-8")).hexdigest()
        if actual != sha:
            raise InvalidInput(
                "the recorded URDF does not match its recorded sha256 (the file was altered)",
                field=f"{source}: {schema.ROBOT_URDF}",
                value=actual[:12],
                expected=sha[:12],
            )
        dirs = tuple(str(d) for d in np.atleast_1d(data.get(schema.ROBOT_PACKAGE_DIRS, np.array([], dtype=str))))
        return cls(
            urdf,
            sha,
            str(data[schema.ROBOT_TOOL_FRAME]),
            str(data.get(schema.ROBOT_SOURCE, "<recorded>")),
            dirs,
            str(data.get(schema.VERSION, "")),
        )

    def robot(self) -> Robot:
        """Rebuild the recorded robot (its mesh folders as recorded). The CLI never does: a record may name any file."""
        return Robot.from_urdf_string(self.urdf, self.tool_frame, source=self.source, package_dirs=self.package_dirs)
