"""A standing posture consistent with the pattern generator's start: the start state of a closed loop.

The loop pattern generator -> stack of tasks -> robot starts still only if every
task of the stack is already satisfied at t = 0: the soles flat on the ground at
the generator's initial footprints, the CoM at the generator's initial CoM, the
waist level at its height. Talos' half-sitting is none of these exactly (its soles
roll 1.7 mrad, its CoM is 5.7 mm ahead of the feet midpoint), so a loop started
from it first moves the robot by the difference -- millimetres, the whole budget of
a standing test.

:func:`standing_posture` solves the joints (and the base's horizontal position;
the base stays level, unrotated, at the waist height, as the plant places it) for
those tasks by Gauss-Newton with pinocchio, staying as close to half-sitting as the
null space allows. ``python -m cosot.models.robot.stance`` prints the result as
the parameter block of a graph file (``configs/stand.toml`` carries one).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import talos


@dataclass(frozen=True)
class Stance:
    base_xy: np.ndarray
    """[2] horizontal base position [m] (the plant's ``base_xy``)"""
    base_height: float
    """base height [m] with the soles at z = 0 (the SoT's ``waist_height``)"""
    joints: np.ndarray
    """[32] joint angles [rad], pinocchio order (the plant's ``q0``, the SoT's ``q_init`` / ``posture_ref``)"""
    residual: float
    """largest task error left [m or rad]"""

    @property
    def q(self) -> np.ndarray:
        return np.concatenate([[self.base_xy[0], self.base_xy[1], self.base_height, 0.0, 0.0, 0.0, 1.0],
                               self.joints])

    @property
    def base_pose(self) -> np.ndarray:
        """(x, y, z, w, x, y, z): the SoT's ``base_pose_init``"""
        return np.array([self.base_xy[0], self.base_xy[1], self.base_height, 1.0, 0.0, 0.0, 0.0])


def standing_posture(left_foot, right_foot, com, base_height: float | None = None,
                     iterations: int = 50, tol: float = 1e-12) -> Stance:
    """Soles flat at ``left_foot`` / ``right_foot`` (x, y, yaw; z = 0), the CoM at ``com`` (x, y, z)."""
    mdl = talos.model()
    data = mdl.createData()
    q_ref = talos.half_sitting()
    height = float(q_ref[2] if base_height is None else base_height)
    frames = [mdl.getFrameId(talos.LEFT_SOLE), mdl.getFrameId(talos.RIGHT_SOLE)]
    targets = [pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, float(f[2])), np.array([f[0], f[1], 0.0]))
               for f in (left_foot, right_foot)]
    com = np.asarray(com, float)
    cols = [0, 1] + list(range(6, mdl.nv))          # base x, y and the joints move; the rest is held
    q = q_ref.copy()
    q[0:2] = com[0:2] - (pin.centerOfMass(mdl, data, q_ref)[0:2] - q_ref[0:2])
    q[2] = height
    residual = np.inf
    for _ in range(iterations):
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        errors, rows = [], []
        for fid, target in zip(frames, targets):
            e = pin.log6(target.actInv(data.oMf[fid])).vector
            J = pin.Jlog6(target.actInv(data.oMf[fid])) @ pin.getFrameJacobian(mdl, data, fid, pin.LOCAL)
            errors.append(e)
            rows.append(J)
        errors.append(pin.centerOfMass(mdl, data, q) - com)
        rows.append(pin.jacobianCenterOfMass(mdl, data, q))
        e = np.concatenate(errors)
        J = np.vstack(rows)[:, cols]
        residual = float(np.abs(e).max())
        if residual < tol:
            break
        pinv = np.linalg.pinv(J)
        posture = np.zeros(len(cols))
        posture[2:] = q_ref[7:] - q[7:]
        dx = -pinv @ e + (np.eye(len(cols)) - pinv @ J) @ posture
        v = np.zeros(mdl.nv)
        v[cols] = dx
        q = pin.integrate(mdl, q, v)
    return Stance(q[0:2].copy(), height, q[7:].copy(), residual)


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:.9f}" for v in values) + "]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosot.models.robot.stance", description=__doc__.split("\n\n")[0])
    ap.add_argument("--feet-y", type=float, default=0.085, help="half the distance between the soles [m]")
    ap.add_argument("--com-height", type=float, default=0.8767, help="CoM height above the soles [m]")
    args = ap.parse_args(argv)
    s = standing_posture((0.0, args.feet_y, 0.0), (0.0, -args.feet_y, 0.0), (0.0, 0.0, args.com_height))
    print(f"# standing_posture: soles at (0, +-{args.feet_y}, 0), CoM at (0, 0, {args.com_height}); "
          f"residual {s.residual:.1e}")
    print("# the sot's [components.parameters]")
    print(f"waist_height = {s.base_height:.9f}")
    print(f"base_pose_init = {_fmt(s.base_pose)}")
    print(f"q_init = {_fmt(s.joints)}")
    print(f"posture_ref = {_fmt(s.joints)}")
    print("# the robot's [components.parameters]")
    print(f"base_xy = {_fmt(s.base_xy)}")
    print(f"q0 = {_fmt(s.joints)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
