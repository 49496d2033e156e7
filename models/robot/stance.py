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
from pathlib import Path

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
    # rounded first and + 0.0: a value of rounding-noise size (-3e-17 on one machine, +2e-17 on another) writes
    # 0.000000000 on both, not -0.000000000 on one of them
    return "[" + ", ".join(f"{round(float(v), 9) + 0.0:.9f}" for v in values) + "]"


def right_hand_pose(s: Stance) -> np.ndarray:
    """The right gripper's pose in the stance, world frame: position [m], quaternion (w, x, y, z)."""
    mdl = talos.model()
    data = mdl.createData()
    pin.framesForwardKinematics(mdl, data, s.q)
    M = data.oMf[mdl.getFrameId(talos.RIGHT_HAND)]
    x, y, z, w = pin.Quaternion(M.rotation).coeffs()
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return np.concatenate([M.translation, [w, x, y, z]])


def _in_frame(pose, origin_xy) -> np.ndarray:
    """``pose`` seen from an unrotated frame on the ground at ``origin_xy``."""
    return np.concatenate([pose[0:3] - [origin_xy[0], origin_xy[1], 0.0], pose[3:7]])


def parameter_files(s: Stance, feet_y: float, com_height: float) -> dict[str, str]:
    """The stance as the parameter files the walking configs include: file name -> TOML text.

    The ``hand_stance_*`` files are the led walk's (configs/follow_human.toml): where the person's hand
    takes Talos' right gripper in this stance, for the person (``human``), the grip, the hand task's rest
    (``hand_reference``) and the footstep decider's rest poses in each sole frame (paper 001 eq. 6)."""
    # the residual as a bound, not its digits: at 1e-14 they are rounding noise that differs between machines
    # (5.8e-15 on one, 6.0e-15 on another), which would make the files differ where the numbers do not
    bound = next((b for b in (1e-12, 1e-9, 1e-6) if s.residual < b), None)
    residual = f"residual < {bound:.0e}" if bound is not None else f"residual {s.residual:.1e}"
    head = (f"# Generated by python -m cosot.models.robot.stance --write: Talos' walking stance, soles flat at\n"
            f"# (0, +-{feet_y}, 0), CoM at (0, 0, {com_height}) ({residual}); do not edit, regenerate.\n")
    sot = (head + "# for the sot (base_open_loop): the start where every task of the walking stack already holds\n"
           f"waist_height = {s.base_height:.9f}\n"
           f"base_pose_init = {_fmt(s.base_pose)}\n"
           f"q_init = {_fmt(s.joints)}\n"
           f"posture_ref = {_fmt(s.joints)}\n")
    robot = (head + "# for the robot: where the plant places Talos before it settles\n"
             f"base_xy = {_fmt(s.base_xy)}\n"
             f"q0 = {_fmt(s.joints)}\n")
    hand = right_hand_pose(s)
    led = "# for the led walk: Talos' right gripper in this stance, "
    human = (head + led + "where the person's hand (level, heading +x) takes it\n"
             f"x0 = {hand[0]:.9f}\ny0 = {hand[1]:.9f}\nz0 = {hand[2]:.9f}\nyaw0 = 0.0\n")
    grip = head + led + "in the frame of the person's hand\n" + f"grip = {_fmt(np.r_[0.0, 0.0, 0.0, hand[3:7]])}\n"
    rest = head + led + "the hand task's rest pose\n" + f"rest = {_fmt(hand)}\n"
    steps = (head + led + "in each sole frame (the decider's Rh_r of eq. 6)\n"
             f"hand_rest_in_left = {_fmt(_in_frame(hand, (0.0, feet_y)))}\n"
             f"hand_rest_in_right = {_fmt(_in_frame(hand, (0.0, -feet_y)))}\n")
    return {"walking_stance_sot.toml": sot, "walking_stance_robot.toml": robot, "hand_stance_human.toml": human,
            "hand_stance_grip.toml": grip, "hand_stance_hand_reference.toml": rest,
            "hand_stance_footsteps.toml": steps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosot.models.robot.stance", description=__doc__.split("\n\n")[0])
    ap.add_argument("--feet-y", type=float, default=talos.WALKING_FEET_Y, help="half the distance between the soles [m]")
    ap.add_argument("--com-height", type=float, default=talos.WALKING_COM_HEIGHT, help="CoM height above the soles [m]")
    ap.add_argument("--write", metavar="DIR", type=Path,
                    help="write walking_stance_{sot,robot}.toml and the led walk's hand_stance_*.toml into DIR "
                         "(configs/params is what the walking configs include) instead of printing them")
    args = ap.parse_args(argv)
    s = standing_posture((0.0, args.feet_y, 0.0), (0.0, -args.feet_y, 0.0), (0.0, 0.0, args.com_height))
    files = parameter_files(s, args.feet_y, args.com_height)
    for name, text in files.items():
        if args.write:
            args.write.mkdir(parents=True, exist_ok=True)
            (args.write / name).write_text(text)
            print(f"wrote {args.write / name}")
        else:
            print(f"# {name}\n{text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
