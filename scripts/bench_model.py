"""FK and Jacobian time per call from Python (median, microseconds).

Usage: python scripts/bench_model.py
"""

from __future__ import annotations

import pinocchio as pin
from _bench import median_time

from robosculpt.model import Q_MID, Robot


def main() -> None:
    robot = Robot.default()
    q = Q_MID.copy()
    m, d, fid = robot.model, robot.data, robot.tool_id
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rows = [
        ("Robot.fk(q) (validated)", median_time(lambda: robot.fk(q), 20000)),
        ("Robot.jacobian(q) (validated)", median_time(lambda: robot.jacobian(q), 20000)),
        ("Robot.fk_and_jacobian(q) (hot path)", median_time(lambda: robot.fk_and_jacobian(q), 20000)),
        ("pin.computeFrameJacobian (raw)", median_time(lambda: pin.computeFrameJacobian(m, d, q, fid, rf), 20000)),
        ("pin.framesForwardKinematics (raw)", median_time(lambda: pin.framesForwardKinematics(m, d, q), 20000)),
    ]
    print("median time per call, 7 blocks of 20000 calls")
    for name, t in rows:
        print(f"  {name:40s} {t * 1e6:7.2f} us")


if __name__ == "__main__":
    main()
