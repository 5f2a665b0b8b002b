"""Design sweep: vary d3 with the URDF-editing functions and rerun Task 1 on each variant.

For each d3 the committed URDF is edited (joint3's origin, which carries d3 in
the standard-DH URDF: xyz = (0, d3, 0)), saved, loaded by Pinocchio, and Task 1
is solved from its own initial configuration. Prints max errors, min sigma of
J_aug and max |qdot| per variant.

Usage: python scripts/design_sweep.py [--values 0.065 0.07 0.075 0.08 0.085]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from robosculpt import ik
from robosculpt._resources import default_urdf_path
from robosculpt.errors import RobosculptError
from robosculpt.model import Robot, edit_urdf
from robosculpt.task import load_spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--values", type=float, nargs="+", default=[0.065, 0.070, 0.075, 0.080, 0.085])
    parser.add_argument("--task", default="task1")
    args = parser.parse_args()
    task = load_spec(args.task).sample()
    print(f"{'d3 (m)':>8} {'max e_p (m)':>12} {'max e_o (rad)':>13} {'min sigma':>10} {'max |qdot| (rad/s)':>19}")
    with tempfile.TemporaryDirectory() as tmp:
        for d3 in args.values:
            path = Path(tmp) / f"d3_{d3:.4f}.urdf"
            edit_urdf(default_urdf_path(), path, joint="joint3", xyz=[0.0, d3, 0.0])
            robot = Robot.from_urdf(path)
            try:
                q0 = ik.initial_configuration(robot, task).q  # from q_mid, as the thesis
                res = ik.solve(robot, task, q0)
            except RobosculptError as exc:
                print(f"{d3:8.4f}  infeasible: {exc}")
                continue
            ep, eo, _ = res.max_errors()
            print(f"{d3:8.4f} {ep:12.3e} {eo:13.3e} {res.sigma[:, -1].min():10.4f} {np.abs(res.qdot[:, :6]).max():19.4f}")


if __name__ == "__main__":
    main()
