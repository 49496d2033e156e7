"""Whole-body torque control of a free-floating humanoid by task prioritization: paper 003 (Sentis and
Khatib, ICRA 2005), as a cosot kernel.

What is where:

* :mod:`dynamics`: the free-floating robot (eq. 1-14): A⁻¹ (the inverse joint-space inertia, eq. 3-6)
  from the tree factorization of M, the nonlinear effects, S̄_q, each task's generalized Jacobian
  J = J_sys S̄_q (eq. 13-14, 29) and drift, and the soles' support as a constraint (N_s);
* :mod:`hierarchy`: the prioritized torques (eq. 21-36) with the bias terms, the feasibility measure and
  the robust law under task singularity (eq. 37-38), the lowest level in the null space of all;
* :mod:`controller`: the levels of eq. 39 (JLC, the operational tasks, FRIC), the references of eq. 44-45
  and the run-time selection S_violating of eq. 42;
* :mod:`kernel`: the ``wbc`` entity (ports, parameters, sample-and-hold state);
* :mod:`reference`: the plain numpy + pinocchio reference (M, J, nle from pinocchio, explicit projectors).
"""

from .controller import Spec
from .kernel import RobotData, build_entity, entity, talos_data

__all__ = ["RobotData", "Spec", "build_entity", "entity", "talos_data"]
