"""Symbolic rigid-body kinematics and dynamics over casadi SX.

:class:`SymbolicRobot` walks a pinocchio model (joints, parents, joint
placements, inertias, frames) and builds, once, the expression graphs that the
casadi Functions of :meth:`SymbolicRobot.functions` share:

- ``<p>_fk(q) -> <key>_pos[3], <key>_rot[3x3]`` for every frame
- ``<p>_frame_jacobians(q) -> <key>_jac[6 x nv]`` for every frame
- ``<p>_com(q) -> com[3], com_jac[3 x nv]``
- ``<p>_kinematics(q)``: all outputs of the three above in one call
- ``<p>_crba(q) -> M[nv x nv]`` (full, symmetric)
- ``<p>_rnea(q, v, a) -> tau[nv]``
- ``<p>_gravity(q) -> g[nv]``
- ``<p>_nle(q, v) -> nle[nv]`` (C(q, v) v + g(q))
- ``<p>_generalized_jacobian(q) -> Sbar[nv x (nv-6)], <key>_gjac[6 x (nv-6)]``
  (paper 003, eq. 13-14; :mod:`cosot.models.robot.free_floating`)

Conventions are pinocchio's, so pinocchio is the ground truth for every
output: q and v as in :mod:`cosot.models.robot.talos` (free flyer position,
quaternion (x, y, z, w), base twist in the base frame); positions [m] and
rotations of frames in the world; Jacobians LOCAL_WORLD_ALIGNED (rows: linear
velocity of the frame origin, then angular velocity, both in world axes); the
mass matrix, torques [N m] and base wrench [N, N m] as pinocchio's crba/rnea.
Like pinocchio, the quaternion is used as given (keep it unit). Outputs are
dense by default (structural zeros written as 0, so a C caller sees plain
arrays); matrices are column-major in generated C (casadi's layout).

Two passes share all trigonometry: a *world* pass (placements in the world)
for kinematics, and a *base* pass (placements in the floating-base frame) for
dynamics, whose quantities do not depend on the base pose; that keeps the
mass matrix free of the base position and orientation.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import casadi as cs
import numpy as np

from . import spatial as sp
from .tree import FREE_FLYER, Tree, read_tree

if TYPE_CHECKING:
    from .free_floating import FreeFloating

_ID3 = np.eye(3)


class SymbolicRobot:
    """Symbolic kinematics and dynamics of one pinocchio model.

    :param model: pinocchio.Model (root free flyer and revolute joints only).
    :param frames: frames to expose, as {key: pinocchio frame name} or a list
        of frame names (then key = name); keys name the Function outputs.
    :param prefix: prefix of the Function names (``<prefix>_fk``, ...).
    :param gravity: world gravity [m/s^2] (3); default ``model.gravity``.
    """

    def __init__(self, model, frames: Mapping[str, str] | Sequence[str], prefix: str,
                 gravity: Sequence[float] | None = None):
        if not prefix.isidentifier():
            raise ValueError(f"prefix {prefix!r} must be a C identifier (it names generated functions)")
        self.tree: Tree = read_tree(model)
        self.prefix = prefix
        self.frames: dict[str, str] = dict(frames) if isinstance(frames, Mapping) else {f: f for f in frames}
        for key, name in self.frames.items():
            if not key.isidentifier():
                raise ValueError(f"frame key {key!r} must be an identifier (it names Function outputs)")
            if name not in self.tree.frames:
                raise ValueError(f"frame {name!r} is not in the pinocchio model {model.name!r}; "
                                 "pass names from [f.name for f in model.frames]")
        self.gravity = np.array(self.tree.gravity if gravity is None else gravity, dtype=float)
        self.nq, self.nv = self.tree.nq, self.tree.nv
        self.q = cs.SX.sym("q", self.nq)
        self.v = cs.SX.sym("v", self.nv)
        self.a = cs.SX.sym("a", self.nv)

    # --- forward passes ---------------------------------------------------

    @functools.cached_property
    def _joint_motion(self) -> list[tuple[cs.SX, cs.SX, cs.SX]]:
        """Per joint: (placement rotation, joint rotation, translation) in its parent frame,
        so that the joint frame is at translation with rotation placement * joint."""
        out = []
        for j in self.tree.joints:
            rot_p, pos_p = sp.const(j.placement_rotation), sp.const(j.placement_translation)
            if j.kind == FREE_FLYER:
                quat_rot = sp.rotation_from_quaternion_xyzw(self.q[j.idx_q + 3:j.idx_q + 7])
                out.append((rot_p, quat_rot, pos_p + cs.mtimes(rot_p, self.q[j.idx_q:j.idx_q + 3])))
            else:
                angle = self.q[j.idx_q]
                out.append((rot_p, sp.rotation_about_axis(j.axis, cs.cos(angle), cs.sin(angle)), pos_p))
        return out

    def _pass(self, from_base: bool) -> list[tuple[cs.SX, cs.SX]]:
        # index 0 is the universe (or, from the base, the floating base's own frame)
        poses: list[tuple[cs.SX, cs.SX]] = [(sp.const(_ID3), cs.SX(3, 1))]
        for j, (rot_p, rot_q, pos) in zip(self.tree.joints, self._joint_motion):
            if from_base and j.kind == FREE_FLYER:
                poses.append(poses[0])
                continue
            rot_par, pos_par = poses[j.parent]
            poses.append((cs.mtimes(cs.mtimes(rot_par, rot_p), rot_q), pos_par + cs.mtimes(rot_par, pos)))
        return poses

    @functools.cached_property
    def world_poses(self) -> list[tuple[cs.SX, cs.SX]]:
        """Per pinocchio joint id: (rotation, position [m]) of the joint frame in the world."""
        return self._pass(from_base=False)

    @functools.cached_property
    def base_poses(self) -> list[tuple[cs.SX, cs.SX]]:
        """Per joint id: (rotation, position) in the floating-base frame (the world if fixed)."""
        return self._pass(from_base=True) if self.tree.root_is_free_flyer else self.world_poses

    def _axis(self, poses, index: int) -> cs.SX:
        rot = poses[index][0]
        axis = self.tree.joint(index).axis
        hit = np.flatnonzero(axis)
        return rot[:, int(hit[0])] if len(hit) == 1 and axis[hit[0]] == 1.0 else cs.mtimes(rot, sp.const(axis))

    @functools.cached_property
    def _world_axes(self) -> dict[int, cs.SX]:
        return {j.index: self._axis(self.world_poses, j.index) for j in self.tree.joints if j.kind != FREE_FLYER}

    # --- kinematics ---------------------------------------------------------

    @functools.cache
    def frame_placement(self, key: str) -> tuple[cs.SX, cs.SX]:
        """(position [m] (3), rotation (3x3)) of a frame in the world."""
        frame = self.tree.frames[self.frames[key]]
        rot, pos = self.world_poses[frame.parent]
        return pos + cs.mtimes(rot, sp.const(frame.translation)), cs.mtimes(rot, sp.const(frame.rotation))

    def _point_jacobian_columns(self, joint: int, point: cs.SX, jac: cs.SX) -> None:
        """Fill, for every joint supporting ``joint``, the LOCAL_WORLD_ALIGNED columns at ``point``."""
        for idx in self.tree.support(joint):
            j = self.tree.joint(idx)
            rot, pos = self.world_poses[idx]
            if j.kind == FREE_FLYER:
                lever = point - pos
                for k in range(3):
                    jac[0:3, j.idx_v + k] = rot[:, k]
                    jac[0:3, j.idx_v + 3 + k] = sp.cross(rot[:, k], lever)
                    jac[3:6, j.idx_v + 3 + k] = rot[:, k]
            else:
                axis = self._world_axes[idx]
                jac[0:3, j.idx_v] = sp.cross(axis, point - pos)
                jac[3:6, j.idx_v] = axis

    @functools.cache
    def frame_jacobian(self, key: str) -> cs.SX:
        """6 x nv Jacobian of a frame, LOCAL_WORLD_ALIGNED (linear rows first)."""
        frame = self.tree.frames[self.frames[key]]
        jac = cs.SX(6, self.nv)
        self._point_jacobian_columns(frame.parent, self.frame_placement(key)[0], jac)
        return jac

    @functools.cached_property
    def _subtree_first_moments(self) -> list[cs.SX]:
        """Per joint id: sum of m c over the subtree [kg m], in the world."""
        moments = [cs.SX(3, 1)]
        for j in self.tree.joints:
            rot, pos = self.world_poses[j.index]
            moments.append(j.mass * (pos + cs.mtimes(rot, sp.const(j.lever))))
        for j in reversed(self.tree.joints):
            moments[j.parent] = moments[j.parent] + moments[j.index]
        return moments

    @functools.cached_property
    def _subtree_masses(self) -> list[float]:
        masses = [0.0] + [j.mass for j in self.tree.joints]
        for j in reversed(self.tree.joints):
            masses[j.parent] += masses[j.index]
        return masses

    def com(self) -> cs.SX:
        """Centre of mass of the whole robot [m], in the world."""
        return self._subtree_first_moments[0] / self.tree.total_mass

    @functools.cache
    def com_jacobian(self) -> cs.SX:
        """3 x nv Jacobian of the centre of mass (pinocchio's jacobianCenterOfMass)."""
        jac = cs.SX(3, self.nv)
        total = self.tree.total_mass
        for j in self.tree.joints:
            rot, pos = self.world_poses[j.index]
            # d com = (1/M) * sum over the subtree of m_i * (velocity of its com)
            moment = self._subtree_first_moments[j.index] - self._subtree_masses[j.index] * pos
            if j.kind == FREE_FLYER:
                for k in range(3):
                    jac[:, j.idx_v + k] = (self._subtree_masses[j.index] / total) * rot[:, k]
                    jac[:, j.idx_v + 3 + k] = sp.cross(rot[:, k], moment) / total
            else:
                jac[:, j.idx_v] = sp.cross(self._world_axes[j.index], moment) / total
        return jac

    # --- dynamics (base frame) ----------------------------------------------

    @functools.cached_property
    def _motion_subspaces(self) -> dict[int, tuple[cs.SX, cs.SX]]:
        """Revolute joint id -> its motion subspace (p x a, a) in the base frame."""
        out = {}
        for j in self.tree.joints:
            if j.kind != FREE_FLYER:
                axis = self._axis(self.base_poses, j.index)
                out[j.index] = (sp.cross(self.base_poses[j.index][1], axis), axis)
        return out

    @functools.cached_property
    def _body_inertias(self) -> list[sp.Inertia]:
        """Per joint id (0: empty): the body's spatial inertia in the base frame."""
        out = [sp.Inertia(0.0, cs.SX(3, 1), cs.SX(3, 3))]
        for j in self.tree.joints:
            rot, pos = self.base_poses[j.index]
            out.append(sp.body_inertia(rot, pos, j.mass, j.lever, j.inertia))
        return out

    @functools.cached_property
    def composite_inertias(self) -> list[sp.Inertia]:
        """Per joint id: the inertia of its whole subtree in the base frame."""
        comp = list(self._body_inertias)
        for j in reversed(self.tree.joints):
            comp[j.parent] = comp[j.parent] + comp[j.index]
        return comp

    @functools.cached_property
    def crba_columns(self) -> dict[int, tuple[cs.SX, cs.SX]]:
        """Revolute joint id -> F = Yc S, the subtree momentum per unit joint rate."""
        return {idx: self.composite_inertias[idx].momentum(*sub) for idx, sub in self._motion_subspaces.items()}

    @functools.cache
    def mass_matrix(self) -> cs.SX:
        """Joint-space inertia matrix M(q) [nv x nv], symmetric (composite rigid body algorithm)."""
        mass = cs.SX(self.nv, self.nv)
        for j in self.tree.joints:
            if j.kind == FREE_FLYER:
                mass[j.idx_v:j.idx_v + 6, j.idx_v:j.idx_v + 6] = self.composite_inertias[j.index].matrix()
                continue
            f_lin, f_ang = self.crba_columns[j.index]
            for anc in self.tree.support(j.index):
                a = self.tree.joint(anc)
                if a.kind == FREE_FLYER:
                    col = cs.vertcat(f_lin, f_ang)
                    mass[a.idx_v:a.idx_v + 6, j.idx_v] = col
                    mass[j.idx_v, a.idx_v:a.idx_v + 6] = col.T
                else:
                    mu, axis = self._motion_subspaces[anc]
                    entry = sp.dot(mu, f_lin) + sp.dot(axis, f_ang)
                    if anc == j.index:
                        entry = entry + self.tree.armature[j.idx_v]
                    mass[a.idx_v, j.idx_v] = entry
                    mass[j.idx_v, a.idx_v] = entry
        return mass

    def _gravity_in_base(self) -> cs.SX:
        if self.tree.root_is_free_flyer:
            return cs.mtimes(self.world_poses[1][0].T, sp.const(self.gravity))
        return sp.const(self.gravity)

    def rnea(self, v: cs.SX, a: cs.SX) -> cs.SX:
        """Inverse dynamics tau = M(q) a + C(q, v) v + g(q) [nv] (recursive Newton-Euler),
        for SX expressions v, a [nv]; gravity is the constructor's.

        For a floating root, tau[0:6] is the base wrench (force [N], torque [N m],
        base frame) the motion would need: zero for a free-floating robot (paper 003,
        eq. 1). Velocities, accelerations and forces are spatial vectors in the base frame.
        """
        zero = cs.SX(3, 1)
        vel = [(zero, zero)] * (len(self.tree.joints) + 1)
        acc = [(zero, zero)] * (len(self.tree.joints) + 1)
        acc[0] = (-self._gravity_in_base(), zero)   # gravity as an upward acceleration of the root
        force: list[tuple[cs.SX, cs.SX]] = [(zero, zero)]
        for j in self.tree.joints:
            if j.kind == FREE_FLYER:
                vel[j.index] = (v[j.idx_v:j.idx_v + 3], v[j.idx_v + 3:j.idx_v + 6])
                acc[j.index] = (a[j.idx_v:j.idx_v + 3] + acc[0][0], a[j.idx_v + 3:j.idx_v + 6])
            else:
                mu, axis = self._motion_subspaces[j.index]
                rate = v[j.idx_v]
                joint_lin, joint_ang = mu * rate, axis * rate
                par_lin, par_ang = vel[j.parent]
                vel[j.index] = (par_lin + joint_lin, par_ang + joint_ang)
                bias_lin, bias_ang = sp.motion_cross(par_lin, par_ang, joint_lin, joint_ang)
                acc_lin, acc_ang = acc[j.parent]
                acc[j.index] = (acc_lin + mu * a[j.idx_v] + bias_lin, acc_ang + axis * a[j.idx_v] + bias_ang)
            body = self._body_inertias[j.index]
            inertial = body.momentum(*acc[j.index])
            gyro = sp.force_cross(*vel[j.index], *body.momentum(*vel[j.index]))
            force.append((inertial[0] + gyro[0], inertial[1] + gyro[1]))
        tau = cs.SX(self.nv, 1)
        for j in reversed(self.tree.joints):
            f_lin, f_ang = force[j.index]
            if j.kind == FREE_FLYER:
                tau[j.idx_v:j.idx_v + 6] = cs.vertcat(f_lin, f_ang)
            else:
                mu, axis = self._motion_subspaces[j.index]
                tau[j.idx_v] = sp.dot(mu, f_lin) + sp.dot(axis, f_ang) + self.tree.armature[j.idx_v] * a[j.idx_v]
            par = force[j.parent]
            force[j.parent] = (par[0] + f_lin, par[1] + f_ang)
        return tau

    # --- free-floating generalized Jacobian (paper 003) -----------------------

    @functools.cached_property
    def free_floating(self) -> "FreeFloating":
        """Paper 003's free-floating quantities (needs a free-flyer root)."""
        from .free_floating import FreeFloating

        return FreeFloating(self)

    def selection_bar(self) -> cs.SX:
        """S̄_q [nv x (nv-6)] of paper 003, eq. 14 (see :class:`FreeFloating`)."""
        return self.free_floating.selection_bar

    def generalized_jacobian(self, key: str) -> cs.SX:
        """Generalized Jacobian J̄ [6 x (nv-6)] of a frame, paper 003 eq. 13-14."""
        return self.free_floating.generalized_jacobian(key)

    # --- casadi Functions ---------------------------------------------------

    def _function(self, suffix: str, inputs: dict[str, cs.SX], outputs: dict[str, cs.SX],
                  dense: bool) -> cs.Function:
        exprs = [cs.densify(e) if dense else e for e in outputs.values()]
        exprs = cs.cse(exprs)
        return cs.Function(f"{self.prefix}_{suffix}", list(inputs.values()), exprs,
                           list(inputs), list(outputs))

    def _placement_outputs(self) -> dict[str, cs.SX]:
        out = {}
        for key in self.frames:
            pos, rot = self.frame_placement(key)
            out[f"{key}_pos"], out[f"{key}_rot"] = pos, rot
        return out

    def fk_function(self, dense: bool = True) -> cs.Function:
        return self._function("fk", {"q": self.q}, self._placement_outputs(), dense)

    def frame_jacobians_function(self, dense: bool = True) -> cs.Function:
        return self._function("frame_jacobians", {"q": self.q},
                              {f"{k}_jac": self.frame_jacobian(k) for k in self.frames}, dense)

    def com_function(self, dense: bool = True) -> cs.Function:
        return self._function("com", {"q": self.q}, {"com": self.com(), "com_jac": self.com_jacobian()}, dense)

    def kinematics_function(self, dense: bool = True) -> cs.Function:
        outputs = self._placement_outputs()
        outputs.update({f"{k}_jac": self.frame_jacobian(k) for k in self.frames})
        outputs.update({"com": self.com(), "com_jac": self.com_jacobian()})
        return self._function("kinematics", {"q": self.q}, outputs, dense)

    def crba_function(self, dense: bool = True) -> cs.Function:
        return self._function("crba", {"q": self.q}, {"M": self.mass_matrix()}, dense)

    def rnea_function(self, dense: bool = True) -> cs.Function:
        inputs = {"q": self.q, "v": self.v, "a": self.a}
        return self._function("rnea", inputs, {"tau": self.rnea(self.v, self.a)}, dense)

    def gravity_function(self, dense: bool = True) -> cs.Function:
        zeros = cs.SX(self.nv, 1)
        return self._function("gravity", {"q": self.q}, {"g": self.rnea(zeros, zeros)}, dense)

    def nle_function(self, dense: bool = True) -> cs.Function:
        return self._function("nle", {"q": self.q, "v": self.v}, {"nle": self.rnea(self.v, cs.SX(self.nv, 1))}, dense)

    def generalized_jacobian_function(self, dense: bool = True) -> cs.Function:
        outputs = {"Sbar": self.selection_bar()}
        outputs.update({f"{k}_gjac": self.generalized_jacobian(k) for k in self.frames})
        return self._function("generalized_jacobian", {"q": self.q}, outputs, dense)

    def functions(self, names: Sequence[str] | None = None, dense: bool = True) -> dict[str, cs.Function]:
        """The Functions by suffix (``fk``, ``frame_jacobians``, ``com``, ``kinematics``,
        ``crba``, ``rnea``, ``gravity``, ``nle``, ``generalized_jacobian``); all by default."""
        builders = {
            "fk": self.fk_function, "frame_jacobians": self.frame_jacobians_function,
            "com": self.com_function, "kinematics": self.kinematics_function,
            "crba": self.crba_function, "rnea": self.rnea_function, "gravity": self.gravity_function,
            "nle": self.nle_function, "generalized_jacobian": self.generalized_jacobian_function,
        }
        if not self.tree.root_is_free_flyer:
            builders.pop("generalized_jacobian")
        chosen = list(builders) if names is None else list(names)
        unknown = [n for n in chosen if n not in builders]
        if unknown:
            raise ValueError(f"unknown function(s) {unknown}; choose among {sorted(builders)}")
        return {n: builders[n](dense=dense) for n in chosen}


@functools.cache
def talos() -> SymbolicRobot:
    """The symbolic Talos (prefix ``talos``, frames :data:`cosot.models.robot.talos.FRAMES`), built once."""
    from . import talos as talos_model

    return SymbolicRobot(talos_model.model(), talos_model.FRAMES, prefix="talos")
