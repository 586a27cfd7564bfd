"""Mechanical state of a model with the fluid: generalized inertia, momentum, energy, initial state.

All quantities include the fluid: the generalized inertia is M + A_q (MuJoCo's mass matrix plus
the configuration-dependent fluid inertia), the kinetic energy is that of the Lamb Lagrangian
(Eqs. 3, 5, 9, 12, 15), the potential energy that of the joint springs (Eq. 7). The fluid terms
come from the same kernel functions the engine plugin runs (:mod:`hydro_plugin.kernel`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin import declaration
from hydro_plugin.declaration import DeclarationError, FluidModel
from hydro_plugin.kernel import generalized, pair_terms, remove_ballast, velocity_product


def fluid_of(model: mujoco.MjModel, fluid: FluidModel | None = None) -> FluidModel:
    """`fluid`, or the model's only fluid declaration."""
    return fluid if fluid is not None else declaration.read(model)


def check(model: mujoco.MjModel) -> FluidModel:
    """The model's fluid, after every check the plugin makes (raises DeclarationError)."""
    fluid = declaration.read(model)
    problem = declaration.unsupported(model)
    if problem is not None:
        raise DeclarationError(problem)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    return fluid


def _positions(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_crb(model, data)
    mujoco.mj_comVel(model, data)


def sphere_centres(fluid: FluidModel, data: mujoco.MjData) -> np.ndarray:
    """Sphere centres in world coordinates, (n, 3) (needs the kinematics of `data`)."""
    return data.geom_xpos[fluid.geoms]


def centre_jacobian(model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel) -> np.ndarray:
    """J (3n, nv): the sphere-centre velocities are J q' (needs the kinematics of `data`)."""
    J = np.zeros((3 * len(fluid.spheres), model.nv))
    for i, s in enumerate(fluid.spheres):
        mujoco.mj_jac(model, data, J[3 * i : 3 * i + 3], None, data.geom_xpos[s.geom], s.body)
    return J


def centre_bias_acceleration(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel
) -> np.ndarray:
    """c = J' q' (3n): the centres' acceleration at q'' = 0 (needs the velocities of `data`)."""
    c = np.zeros(3 * len(fluid.spheres))
    jacdot = np.zeros((3, model.nv))
    for i, s in enumerate(fluid.spheres):
        mujoco.mj_jacDot(model, data, jacdot, None, data.geom_xpos[s.geom], s.body)
        c[3 * i : 3 * i + 3] = jacdot @ data.qvel
    return c


def check_separation(fluid: FluidModel, centres: np.ndarray) -> None:
    """Raise DeclarationError if any two fluid spheres overlap (centre distance <= R_i + R_j)."""
    for i, j in fluid.pairs:
        d = float(np.linalg.norm(centres[j] - centres[i]))
        a, b = fluid.spheres[i], fluid.spheres[j]
        if not d > a.R + b.R:
            raise DeclarationError(
                f"fluid spheres '{a.name}' and '{b.name}' overlap: centre distance {d:.6g} <= "
                f"R + R = {a.R + b.R:.6g}"
            )


def fluid_terms(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(J, V, A, g) at the state of `data`: centre Jacobian, sphere velocities (3n), the fluid
    inertia that the plugin adds to MuJoCo's, A_0 + A(P) less the ballast (3n, 3n), and the
    fluid's velocity force on the centres, g = -(dA/dt) V + dT/dP - A J' q' (3n)."""
    fluid = fluid_of(model, fluid)
    _positions(model, data)
    J = centre_jacobian(model, data, fluid)
    V = J @ data.qvel
    n = len(fluid.spheres)
    A, g = np.zeros((3 * n, 3 * n)), np.zeros(3 * n)
    P = np.ascontiguousarray(sphere_centres(fluid, data)).ravel()
    status = pair_terms(fluid.rho, fluid.variant_code, fluid.radii, P, V, A, g)
    if status >= 0:
        i, j = fluid.pairs[status]
        raise FloatingPointError(
            f"fluid spheres '{fluid.spheres[i].name}' and '{fluid.spheres[j].name}' have "
            f"coincident centres; the line of centres is undefined"
        )
    velocity_product(A, centre_bias_acceleration(model, data, fluid), g)
    remove_ballast(fluid.ballasts, A)
    return J, V, A, g


def generalized_terms(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(A_q, G_q): the generalized fluid inertia J^T A J (nv, nv) and force J^T g (nv,).

    The generalized fluid force at acceleration q'' is -A_q q'' + G_q."""
    J, _, A, g = fluid_terms(model, data, fluid)
    A_q, G_q = np.zeros((model.nv, model.nv)), np.zeros(model.nv)
    generalized(J, A, g, A_q, G_q)
    return A_q, G_q


def generalized_inertia(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """M(q) + J^T A(P) J, the full generalized inertia of bodies and fluid, (nv, nv)."""
    A_q, _ = generalized_terms(model, data, fluid)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M + A_q


def sphere_dofs(model: mujoco.MjModel, fluid: FluidModel | None = None) -> np.ndarray:
    """Indices of the dofs that move a fluid sphere centre."""
    fluid = fluid_of(model, fluid)
    data = mujoco.MjData(model)
    _positions(model, data)
    return np.flatnonzero(np.any(centre_jacobian(model, data, fluid) != 0, axis=0))


def kinetic_energy(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> float:
    """Kinetic energy of shells, internal masses and fluid: 1/2 q'.(M + A_q) q'."""
    return 0.5 * float(data.qvel @ generalized_inertia(model, data, fluid) @ data.qvel)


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

    Bodies (ballast included) contribute sum m_b v_b; the fluid adds the rest of its impulse,
    (A_0 + A(P) - ballast) V, summed over the spheres.
    """
    _, V, A, _ = fluid_terms(model, data, fluid)
    mujoco.mj_comVel(model, data)
    mujoco.mj_subtreeVel(model, data)
    bodies = model.body_subtreemass[0] * data.subtree_linvel[0]
    return bodies + (A @ V).reshape(-1, 3).sum(axis=0)


def set_zero_sphere_momenta(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> None:
    """Set the sphere-dof velocities so every sphere's generalized momentum dL/dq' is zero.

    The other velocities (internal masses) are kept. Solves
    (M + A_q)[S, S] q'_S = -(M + A_q)[S, R] q'_R over the sphere dofs S and the rest R.
    """
    fluid = fluid_of(model, fluid)
    _positions(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    inertia = generalized_inertia(model, data, fluid)
    spheres = sphere_dofs(model, fluid)
    others = np.setdiff1d(np.arange(model.nv), spheres)
    data.qvel[spheres] = -np.linalg.solve(
        inertia[np.ix_(spheres, spheres)], inertia[np.ix_(spheres, others)] @ data.qvel[others]
    )
