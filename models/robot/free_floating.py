"""Free-floating quantities of paper 003 (Sentis & Khatib, ICRA 2005), section II.

The robot's generalized velocity is (ẋ_base, q̇): here pinocchio's free-flyer
twist v[0:6] (base frame) and the joint rates v[6:]. A_sys is the mass matrix
(eq. 1), split into base/robot blocks A_bb, A_br, A_rb, A_rr (eq. 5). With no
external force the spatial momentum A_bb ẋ_base + A_br q̇ is conserved (eq. 11-12);
when it is zero, ẋ_base = -A_bb^-1 A_br q̇ and a task x moves at

    ẋ = J_sys S̄_q q̇ = (J_r - J_b A_bb^-1 A_br) q̇ = J̄ q̇,         (eq. 13-14)
    S̄_q = [-A_bb^-1 A_br; I]   (= A_sys^-1 S_q^T A of eq. 3, A of eq. 6).

J̄ does not depend on the coordinates chosen for ẋ_base: a change T of base
velocity coordinates maps J_b -> J_b T^-1, A_bb -> T^-T A_bb T^-1 and
A_br -> T^-T A_br, which leaves J_b A_bb^-1 A_br unchanged. So pinocchio's
body-frame base twist gives the paper's J̄ exactly.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import casadi as cs

from . import spatial as sp

if TYPE_CHECKING:
    from .symbolic import SymbolicRobot


class FreeFloating:
    """S̄_q and generalized Jacobians of a :class:`SymbolicRobot` with a free-flyer root."""

    def __init__(self, robot: "SymbolicRobot"):
        if not robot.tree.root_is_free_flyer:
            raise ValueError("the generalized Jacobian (paper 003, eq. 13-14) needs a free-floating root joint")
        self.robot = robot
        self.n_joints = robot.nv - 6

    @functools.cached_property
    def selection_bar(self) -> cs.SX:
        """S̄_q = [-A_bb^-1 A_br; I] [nv x (nv-6)] (eq. 14): joint rates -> the
        generalized velocity with zero spatial momentum (eq. 12 with a zero constant).

        A_bb is the composite inertia of the whole robot in the base frame and the
        columns of A_br are the CRBA's F = Yc S. A_bb^-1 is applied through its
        structure: with c = h/m the centre of mass and I_C the rotational inertia
        about it, A_bb (v, w) = (f, n) solves to w = I_C^-1 (n - c x f), v = f/m + c x w.
        """
        rob = self.robot
        whole = rob.composite_inertias[1]
        mass, h = rob.tree.total_mass, whole.first_moment
        centre = h / mass
        hh, h2 = cs.mtimes(h, h.T), sp.dot(h, h)
        # I_C = I_O - (|h|^2 I - h h^T) / m   (parallel-axis theorem, backwards)
        about_com = sp.symmetric({(i, k): whole.rotational[i, k] - ((h2 if i == k else 0) - hh[i, k]) / mass
                                  for i, k in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))})
        inv_about_com = sp.inverse_symmetric(about_com)
        sbar = cs.SX(rob.nv, self.n_joints)
        for j in rob.tree.joints[1:]:
            f_lin, f_ang = rob.crba_columns[j.index]          # column j of A_br (eq. 5)
            ang = cs.mtimes(inv_about_com, f_ang - sp.cross(centre, f_lin))
            lin = f_lin / mass + sp.cross(centre, ang)
            sbar[0:6, j.idx_v - 6] = -cs.vertcat(lin, ang)     # -A_bb^-1 A_br (eq. 13-14)
            sbar[j.idx_v, j.idx_v - 6] = 1
        return sbar

    @functools.cached_property
    def _base_twist_world(self) -> tuple[cs.SX, cs.SX]:
        """Base (linear, angular) velocity per unit joint rate under zero momentum,
        in world axes (3 x n each): shared by every frame's J̄."""
        rot = self.robot.world_poses[1][0]
        top = self.selection_bar[0:6, :]
        return cs.mtimes(rot, top[0:3, :]), cs.mtimes(rot, top[3:6, :])

    @functools.cache
    def generalized_jacobian(self, key: str) -> cs.SX:
        """J̄ = J_sys S̄_q [6 x (nv-6)] of a frame (eq. 13-14), rows LOCAL_WORLD_ALIGNED
        (frame-origin linear velocity, then angular velocity, world axes): with zero
        spatial momentum the frame twist is J̄ times the joint rates alone."""
        rob = self.robot
        jac = rob.frame_jacobian(key)
        lin, ang = self._base_twist_world
        lever = rob.frame_placement(key)[0] - rob.world_poses[1][1]
        out = cs.SX(6, self.n_joints)
        for col in range(self.n_joints):
            # J_r + J_b S̄_top: the compensating base twist seen at the frame origin (eq. 13)
            out[0:3, col] = jac[0:3, 6 + col] + lin[:, col] + sp.cross(ang[:, col], lever)
            out[3:6, col] = jac[3:6, 6 + col] + ang[:, col]
        return out
