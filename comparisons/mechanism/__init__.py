"""Independent reference: the Lagrangian dynamics of any mechanism of fluid spheres.

A second reference next to :mod:`comparisons.reference` (two spheres, internal masses): any
kinematic tree of rigid bodies on slide and hinge joints, some of which carry fluid spheres
(Dear, Kelly, Choset, "Control and Locomotion of Hydrodynamically Coupled Rigid Spheres",
Secs. II-III). Geometry and parameters are read out of a compiled ``mujoco.MjModel`` and its
``coupled_spheres.fluid`` declaration; the dynamics is derived and integrated here, sharing
nothing with the plugin's kernel or with MuJoCo's dynamics (no ``mj_step``, ``mj_forward``,
``mj_fullM``, ``mj_rne``, Jacobians...).

Physics
-------
Coordinates ``q``: one per slide or hinge joint (MuJoCo order); ``q - qpos0`` moves the body.
Joints may be *prescribed* (rheonomic: ``q_j(t)`` with its rates given); the others are free.

* Bodies: ``T_b = sum 1/2 m |v_com|^2 + 1/2 omega.I omega`` (``body_mass``, ``body_ipos``,
  ``body_inertia``, ``body_iquat``), by the forward kinematics of :mod:`.kinematics`. A fluid
  sphere's body mass is its shell mass (``bodymass="shell"``; for ``"shell+added"`` files the
  isolated added mass is subtracted); a *ballast* (a tagged body without geoms, MuJoCo's copy
  of the isolated added mass, :mod:`mjcf.schema`) has no mass here, ``A_0`` carries it.
* Fluid (Eqs. 3, 9, 12 superposed over pairs): ``T_f = 1/2 V.(A_0 + A(P)) V``, ``V`` the sphere
  centre velocities, ``A_0 = diag((2/3) pi rho R_i^3)`` (at the centre, translation only: a
  sphere turning about its centre moves no fluid), and per pair, along the line of centres
  ``e`` the self excess ``(2/3) pi rho R_i^3 3 R1^3 R2^3 / d^6`` and coupling ``-N_x =
  -2 pi rho R1^3 R2^3 / d^3`` (Eq. 3); across it coupling ``+N_y = N_x / 2`` and self excess the
  same ("paper") or ``(2/3) pi rho R_i^3 (3/4) R1^3 R2^3 / d^6`` ("lamb") (Eq. 9). Each block is
  ``phi I + psi e e^T``; coefficients are evaluated at ``max(d, R_i + R_j)``.
* Potential: ``V = sum 1/2 k (q - qpos_spring)^2 - sum m g.x_com``.
* Generalized forces: ``-c q'`` (``dof_damping``), ``<general>`` joint actuators
  ``gear (gain ctrl + b0 + b1 L + b2 L')`` with ``L = gear q`` (ctrl from the caller, zero by
  default), and optional user forces ``Q(t, q, q')``.

Euler-Lagrange of ``L = T_b + T_f - V`` for the free coordinates: ``(M(q) + Js^T (A_0 + A) Js)
q_f'' = Q - (velocity and prescribed-acceleration terms)``, exactly (:mod:`.dynamics`; the
pair terms are derived with sympy in :mod:`.fluid`), integrated with DOP853 (rtol 1e-10, atol
1e-12 by default). Joint limits, contacts and collisions are not modelled.

Unsupported (``NotImplementedError`` naming the element): free and ball joints, mocap bodies,
equality constraints, frictionloss, polynomial springs/damping, actuators other than
fixed-gain ``<general>`` on a joint, MuJoCo's own fluid model.

API: :meth:`Mechanism.from_model`, :func:`simulate` -> :class:`Trajectory`, :func:`energy`,
:func:`momentum`, :func:`angular_momentum`, :func:`zero_momentum_rate`,
:func:`zero_impulse_displacement`; model builders in :mod:`.examples`.
"""

from comparisons.mechanism.dynamics import accelerations, angular_momentum, energy, momentum
from comparisons.mechanism.simulate import (
    Trajectory,
    simulate,
    zero_impulse_displacement,
    zero_momentum_rate,
)
from comparisons.mechanism.tree import Mechanism

__all__ = [
    "Mechanism",
    "Trajectory",
    "accelerations",
    "angular_momentum",
    "energy",
    "momentum",
    "simulate",
    "zero_impulse_displacement",
    "zero_momentum_rate",
]
