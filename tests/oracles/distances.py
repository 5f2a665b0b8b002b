"""Distances recomputed without the package's collision scene: coal on Pinocchio's own collision model of a URDF."""

import coal
import numpy as np
import pinocchio as pin


def arm_head_oracle(urdf_text, q, centre, rotation, semi_axes, tool_frame="tool"):
    """min over the rows of q of the smallest distance (m) from the arm's collision objects to the head ellipsoid.

    The body that carries the tool frame (RoBoSculpt's link 7, which mills inside the head) is not the arm.
    """
    model = pin.buildModelFromXML(urdf_text)
    geom = pin.buildGeomFromUrdfString(model, urdf_text, pin.GeometryType.COLLISION)
    data, gdata = model.createData(), pin.GeometryData(geom)
    tool_joint = model.frames[model.getFrameId(tool_frame)].parentJoint
    head = coal.Ellipsoid(*np.asarray(semi_axes, dtype=float))
    head_pose = coal.Transform3s(np.asarray(rotation, dtype=float), np.asarray(centre, dtype=float))
    best = np.inf
    for qk in q:
        pin.updateGeometryPlacements(model, data, geom, gdata, qk)
        for k, obj in enumerate(geom.geometryObjects):
            if obj.parentJoint == tool_joint:
                continue
            M = gdata.oMg[k]
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            best = min(best, coal.distance(obj.geometry, coal.Transform3s(M.rotation, M.translation), head, head_pose, req, res))
    return best
