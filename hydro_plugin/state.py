"""Mechanical state of a model with the fluid: generalized inertia, momentum, energy, initial state.

All quantities include the fluid: the generalized inertia is M + A_q (MuJoCo's mass matrix plus
the configuration-dependent fluid inertia), the kinetic energy is that of the Lamb Lagrangian
(Eqs. 3, 5, 9, 12, 15), the potential energy that of the joint springs (Eq. 7).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin.fluid_model import FluidModel, check_separation, read_fluid_model, sphere_centres
from hydro_plugin.forces import added_inertia, excess_impulse, excess_kinetic_energy


def _positions(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_crb(model, data)


def generalized_inertia(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """M(q) + J^T A(P) J, the full generalized inertia of bodies and fluid, (nv, nv)."""
    fluid = fluid or read_fluid_model(model)
    _positions(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    A = added_inertia(fluid, sphere_centres(fluid, data))
    return M + fluid.jac.T @ A @ fluid.jac


def sphere_dofs(fluid: FluidModel) -> np.ndarray:
    """Indices of the dofs that move a fluid sphere centre."""
    return np.flatnonzero(np.any(fluid.jac != 0, axis=0))


def kinetic_energy(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> float:
    """Kinetic energy of shells, internal masses and fluid: 1/2 q'.(M + A_q) q'."""
    fluid = fluid or read_fluid_model(model)
    _positions(model, data)
    Mv = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, Mv, data.qvel)
    return 0.5 * float(data.qvel @ Mv) + excess_kinetic_energy(
        fluid, sphere_centres(fluid, data), data.qvel
    )


def spring_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Potential energy of the linear joint springs, sum 1/2 k (q - q_spring)^2 (Eq. 7)."""
    energy = 0.0
    for j in np.flatnonzero(model.jnt_stiffness):
        if int(model.jnt_type[j]) not in (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE):
            raise ValueError("spring_energy handles slide and hinge joint springs only")
        adr = model.jnt_qposadr[j]
        energy += 0.5 * model.jnt_stiffness[j] * (data.qpos[adr] - model.qpos_spring[adr]) ** 2
    return float(energy)


def total_energy(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> float:
    """Kinetic (bodies and fluid) plus spring energy."""
    return kinetic_energy(model, data, fluid) + spring_energy(model, data)


def linear_momentum(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """Total linear momentum of shells, internal masses and fluid impulse, (3,).

    Bodies (with the isolated added mass in each sphere's body mass) contribute sum m_b v_b;
    the fluid adds its configuration-dependent impulse A(P) V.
    """
    fluid = fluid or read_fluid_model(model)
    _positions(model, data)
    mujoco.mj_comVel(model, data)
    mujoco.mj_subtreeVel(model, data)
    bodies = model.body_subtreemass[0] * data.subtree_linvel[0]
    return bodies + excess_impulse(fluid, sphere_centres(fluid, data), data.qvel).sum(axis=0)


def set_zero_sphere_momenta(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> None:
    """Set the sphere-dof velocities so every sphere's generalized momentum dL/dq' is zero.

    The other velocities (internal masses) are kept. Solves
    (M + A_q)[S, S] q'_S = -(M + A_q)[S, R] q'_R over the sphere dofs S and the rest R.
    """
    fluid = fluid or read_fluid_model(model)
    _positions(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    inertia = generalized_inertia(model, data, fluid)
    spheres = sphere_dofs(fluid)
    others = np.setdiff1d(np.arange(model.nv), spheres)
    data.qvel[spheres] = -np.linalg.solve(
        inertia[np.ix_(spheres, spheres)], inertia[np.ix_(spheres, others)] @ data.qvel[others]
    )
