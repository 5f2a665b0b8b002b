"""The committed URDF read independently of robosculpt's Robot: Pinocchio's own model and FK, and its XML's joints."""

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robosculpt._resources import default_urdf_path


@dataclass
class UrdfOracle:
    model: object
    data: object
    frame: int
    joints: list  # movable joints in q's order
    prismatic: list  # per joint
    base: str  # the root link (never a joint's child)

    def fk(self, q):
        """(n, 4, 4) the tool frame's poses by Pinocchio's FK of each row of q."""
        out = []
        for row in np.atleast_2d(q):
            pin.forwardKinematics(self.model, self.data, np.asarray(row, dtype=float))
            out.append(pin.updateFramePlacement(self.model, self.data, self.frame).homogeneous.copy())
        return np.array(out)


def committed_urdf(tool="tool"):
    text = default_urdf_path().read_text()
    model = pin.buildModelFromXML(text)
    root = ET.fromstring(text)
    children = {j.find("child").get("link") for j in root.iter("joint")}
    (base,) = [link.get("name") for link in root.iter("link") if link.get("name") not in children]
    types = {j.get("name"): j.get("type") for j in root.iter("joint")}
    joints = list(model.names[1:])
    return UrdfOracle(model, model.createData(), model.getFrameId(tool), joints, [types[n] == "prismatic" for n in joints], base)
