"""Mechanical state of a model with the fluid: generalized inertia, momentum, energy, initial state.

All quantities include the fluid: the generalized inertia is M + A_q (MuJoCo's mass matrix plus
the configuration-dependent fluid inertia), the kinetic energy is that of the Lamb Lagrangian
(Eqs. 3, 5, 9, 12, 15), the potential energy that of the joint springs (Eq. 7). The fluid terms
(:mod:`hydro_plugin.inertia`, re-exported here) come from the same kernel functions the engine
plugin runs (:mod:`hydro_plugin.kernel`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin import user_warning
from hydro_plugin.declaration import FluidModel
from hydro_plugin.inertia import (
    centre_bias_acceleration,
    centre_jacobian,
    check,
    check_separation,
    fluid_of,
    fluid_terms,
    generalized_inertia,
    generalized_terms,
    positions,
    sphere_centres,
    sphere_dofs,
)

#: The Python API: this module's energies, momenta and initial states, and the fluid terms of
#: :mod:`hydro_plugin.inertia` it builds them on.
__all__ = [
    "centre_bias_acceleration",
    "centre_jacobian",
    "check",
    "check_separation",
    "fluid_of",
    "fluid_terms",
    "generalized_inertia",
    "generalized_terms",
    "positions",
    "sphere_centres",
    "sphere_dofs",
    "kinetic_energy",
    "spring_energy",
    "gravity_on",
    "gravity_energy",
    "total_energy",
    "linear_momentum",
    "angular_momentum",
    "set_zero_sphere_momenta",
    "inverse_dynamics",
]


def kinetic_energy(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> float:
    """Kinetic energy of shells, internal masses and fluid: 1/2 q'.(M + A_q) q' (Eqs. 3, 5, 9).

    General for every joint type (q' is MuJoCo's qvel: angular velocities for ball and free
    joints, nv entries)."""
    return 0.5 * float(data.qvel @ generalized_inertia(model, data, fluid) @ data.qvel)


_SLIDE, _HINGE = int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)
_BALL, _FREE = int(mujoco.mjtJoint.mjJNT_BALL), int(mujoco.mjtJoint.mjJNT_FREE)


def _polynomial_energy(a: float, b: float, c: float, x: float) -> float:
    """U(x) = a x^2/2 + b x^3/3 + c x^4/4: the integral of MuJoCo's spring force magnitude
    f(x) = a x + b x^2 + c x^3 (``jnt_stiffness``, ``jnt_stiffnesspoly``)."""
    return a * x**2 / 2.0 + b * x**3 / 3.0 + c * x**4 / 4.0


def _spring_reference(model: mujoco.MjModel, data: mujoco.MjData, j: int) -> np.ndarray:
    """The spring's rest configuration of joint `j`: ``qpos_spring``, or the plastic reference
    ``data.plastic`` of a joint with a spring yield (``jnt_plasticadr >= 0``)."""
    width = {_SLIDE: 1, _HINGE: 1, _BALL: 4, _FREE: 7}[int(model.jnt_type[j])]
    adr = int(model.jnt_qposadr[j])
    reference = np.array(model.qpos_spring[adr : adr + width])
    plastic = int(model.jnt_plasticadr[j]) if hasattr(model, "jnt_plasticadr") else -1
    if plastic >= 0:
        n = 4 if width == 4 else 1
        reference[-n:] = data.plastic[plastic : plastic + n]
    return reference


def _rotation_vector(quat: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The rotation r (3,) from `reference` to `quat` (axis times angle, |r| <= pi), MuJoCo's
    ``mju_subQuat`` of the normalized joint quaternion: the ball spring's displacement."""
    q = np.array(quat, dtype=float)
    q /= np.linalg.norm(q)
    r = np.zeros(3)
    mujoco.mju_subQuat(r, q, np.asarray(reference, dtype=float))
    return r


def spring_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Potential energy of the joint springs (Eq. 7 for the paper's slide springs), every joint
    type, by MuJoCo's definition of its passive spring force.

    Slide and hinge: ``U(x)``, ``x = q - q_spring``. Ball: ``U(|r|)``, ``r`` the rotation vector
    from the spring's reference quaternion to the joint's (MuJoCo's spring torque is
    ``-f(|r|) r/|r|``, whose potential this is). Free: ``U(|x - x_spring|)`` for the
    translation plus ``U(|r|)`` for the rotation, with the joint's one stiffness. ``U`` is the
    integral of the stiffness polynomial (:func:`_polynomial_energy`); a spring with a yield
    threshold is measured from its current plastic reference. Zero when springs are disabled.
    Tendon springs raise ValueError naming the tendon (not modelled here). Gravity's potential
    is not included.
    """
    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_SPRING):
        return 0.0
    for t in np.flatnonzero(model.tendon_stiffness):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, int(t)) or f"#{t}"
        raise ValueError(f"spring_energy does not model tendon springs (tendon '{name}')")
    poly = model.jnt_stiffnesspoly.reshape(model.njnt, mujoco.mjNPOLY)
    energy = 0.0
    for j in range(model.njnt):
        a, b, c = float(model.jnt_stiffness[j]), float(poly[j, 0]), float(poly[j, 1])
        if a == b == c == 0.0:
            continue
        kind, adr = int(model.jnt_type[j]), int(model.jnt_qposadr[j])
        reference = _spring_reference(model, data, j)
        if kind in (_SLIDE, _HINGE):
            energy += _polynomial_energy(a, b, c, float(data.qpos[adr] - reference[0]))
            continue
        if kind == _FREE:
            dx = np.asarray(data.qpos[adr : adr + 3]) - reference[:3]
            energy += _polynomial_energy(a, b, c, float(np.linalg.norm(dx)))
            adr, reference = adr + 3, reference[3:]
        r = _rotation_vector(data.qpos[adr : adr + 4], reference)
        energy += _polynomial_energy(a, b, c, float(np.linalg.norm(r)))
    return float(energy)


def gravity_on(model: mujoco.MjModel) -> bool:
    """Whether MuJoCo applies gravity: ``opt.gravity`` nonzero and ``mjDSBL_GRAVITY`` clear."""
    disabled = model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    return not disabled and bool(np.any(model.opt.gravity != 0.0))


def _ballast_bodies(model: mujoco.MjModel, fluid: FluidModel) -> np.ndarray:
    """Body ids of the fluid's ballasts: the bodies it tags that hold no geom (mjcf/schema.py)."""
    tagged = np.asarray(model.body_plugin) == fluid.instance
    return np.flatnonzero(tagged & (np.asarray(model.body_geomnum) == 0))


def gravity_energy(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> float:
    """Potential energy of gravity as the model applies it: V_g = -sum_b (1 - c_b) m_b g.x_b.

    The sum runs over MuJoCo's bodies (shells, internal masses, arms; x_b the body's centre of
    mass ``xipos``, m_b ``body_mass``, c_b its ``gravcomp``, whose upward force -c_b m_b g at
    x_b MuJoCo adds among the passive forces, so not when springs and dampers are both
    disabled). Zero when gravity is off (:func:`gravity_on`).

    What it leaves out, and why: the added mass is inertia, not weight. Gravity on the fluid
    is held by its hydrostatic pressure -rho g.x, which adds linearly to the potential flow's
    Bernoulli pressure; its whole effect on a sphere is Archimedes' buoyancy -rho (4/3) pi R^3
    g at the centre, whatever the motion. The model has no hydrostatic pressure, so it has no
    buoyancy either: gravity weighs the bodies alone, as if the fluid had no weight. (A model
    that wants buoyancy can give a sphere's body ``gravcomp = rho (4/3) pi R^3 / m_b``, whose
    force acts at the body's centre of mass, the sphere's centre when they coincide; it then
    enters here through c_b.)

    The ballast (a tagged body without geom carrying part of A_0 for MuJoCo's mass matrix) is
    fluid inertia and has no weight. MuJoCo weighs every body by its ``body_mass``; the ballast's
    ``gravcomp = 1``, which :mod:`hydro_plugin.declaration` requires of every ballast when the
    model is loaded, cancels that weight exactly, so c_b = 1 and it contributes nothing here.
    MuJoCo skips its whole passive stage when springs and dampers are both disabled (the gravity
    compensation and the fluid plugin with it); with gravity on, a ballast of nonzero mass then
    weighs, and this raises ValueError naming it.
    """
    if not gravity_on(model):
        return 0.0
    fluid = fluid_of(model, fluid)
    weight = np.array(model.body_mass, dtype=float)
    passive_off = int(mujoco.mjtDisableBit.mjDSBL_SPRING) | int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
    if model.ngravcomp == 0 and np.any(np.asarray(model.body_gravcomp) != 0):
        user_warning.warn(
            "body_gravcomp is set but the model was compiled without gravity compensation "
            "(ngravcomp = 0), so MuJoCo applies none (mj_setConst recounts it); the energy "
            "weighs every body fully, as MuJoCo does"
        )
    elif model.opt.disableflags & passive_off != passive_off:
        weight *= 1.0 - np.asarray(model.body_gravcomp)  # a ballast's c_b = 1: no weight
    else:
        for b in _ballast_bodies(model, fluid):
            if weight[b] != 0.0:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(b)) or f"#{b}"
                raise ValueError(
                    f"fluid ballast '{name}' (mass {weight[b]:.6g}) weighs under gravity: springs "
                    "and dampers are both disabled, so MuJoCo skips its passive stage, the "
                    "ballast's gravcomp and the fluid plugin with it; enable springs or dampers"
                )
    mujoco.mj_kinematics(model, data)
    return -float(weight @ (np.asarray(data.xipos) @ np.asarray(model.opt.gravity)))


def total_energy(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> float:
    """Kinetic energy of bodies and fluid (:func:`kinetic_energy`) plus the joint springs'
    (:func:`spring_energy`) plus gravity's on the bodies (:func:`gravity_energy`: no weight for
    the fluid's inertia, no buoyancy; raises ValueError for a ballast that MuJoCo weighs).

    The Hamiltonian of the model's Lagrangian L = T - V_spring - V_g (Eqs. 3, 5, 7, 9): constant
    along a motion that no actuator, damper, contact or applied force does work on."""
    fluid = fluid_of(model, fluid)
    potential = spring_energy(model, data) + gravity_energy(model, data, fluid)
    return kinetic_energy(model, data, fluid) + potential


def linear_momentum(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """Total linear momentum of shells, internal masses and fluid impulse, (3,).

    Valid for any kinematic tree: the bodies (ballast included, bodies fixed to the world at
    zero velocity) contribute their total mass times the velocity of their common centre of
    mass (MuJoCo's ``mj_subtreeVel`` of the world body); the fluid adds the rest of its impulse,
    (A_0 + A(P) - ballast) V, summed over the spheres. It is conserved when no external force
    acts; a sphere fixed to the world is such a force (its support holds it against the flow).
    """
    _, V, A, _ = fluid_terms(model, data, fluid)
    mujoco.mj_subtreeVel(model, data)
    bodies = model.body_subtreemass[0] * data.subtree_linvel[0]
    return bodies + (A @ V).reshape(-1, 3).sum(axis=0)


def angular_momentum(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    fluid: FluidModel | None = None,
    about: np.ndarray | None = None,
) -> np.ndarray:
    """Total angular momentum about the point `about` (default: the world origin), (3,).

    Bodies: MuJoCo's ``subtree_angmom`` of the world body (about the system's centre of mass)
    moved to `about`; fluid: the moment of each sphere's impulse at its centre,
    sum_i (P_i - about) x ((A_0 + A(P) - ballast) V)_i (a sphere turning about its own centre
    carries no fluid impulse). The Noether quantity of rotations about `about`: conserved when
    no external torque acts about it (MuJoCo's rotational inertia of each body included).
    """
    _, V, A, _ = fluid_terms(model, data, fluid)
    mujoco.mj_subtreeVel(model, data)
    o = np.zeros(3) if about is None else np.asarray(about, dtype=float)
    com = data.subtree_com[0]
    bodies = data.subtree_angmom[0] + np.cross(
        com - o, model.body_subtreemass[0] * data.subtree_linvel[0]
    )
    fluid = fluid_of(model, fluid)
    impulse = (A @ V).reshape(-1, 3)
    return bodies + np.cross(sphere_centres(fluid, data) - o, impulse).sum(axis=0)


def set_zero_sphere_momenta(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> None:
    """Set the velocities of the sphere dofs S so that the generalized momentum dL/dq'_S of
    bodies and fluid is zero along each of them; the other dofs' velocities are kept.

    S (:func:`sphere_dofs`, at the current configuration) are the dofs that move a sphere
    centre, for any joints. Solves (M + A_q)[S, S] q'_S = -(M + A_q)[S, R] q'_R, R the rest.
    For the paper's slide joints this is each sphere's zero momentum along its axis; for a
    free joint carrying a sphere, zero linear momentum of everything it carries (and zero
    angular momentum about its anchor where a centre lies off the anchor); for a hinge that
    moves a sphere, zero angular momentum about the hinge axis of the bodies it carries and of
    the fluid impulse they set up (dL/dtheta' = axis . sum (x - anchor) x p). Raises
    DeclarationError (naming the spheres) if two spheres overlap.
    """
    fluid = fluid_of(model, fluid)
    positions(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    spheres = sphere_dofs(model, fluid, data)
    if spheres.size == 0:
        return
    inertia = generalized_inertia(model, data, fluid)
    others = np.setdiff1d(np.arange(model.nv), spheres)
    data.qvel[spheres] = -np.linalg.solve(
        inertia[np.ix_(spheres, spheres)], inertia[np.ix_(spheres, others)] @ data.qvel[others]
    )


def inverse_dynamics(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """The generalized force (nv,) that gives the acceleration ``data.qacc`` at the state of
    `data` with the fluid: ``mujoco.mj_inverse``'s ``qfrc_inverse``, corrected for the fluid's
    inertia (also written to ``data.qfrc_inverse``).

    mj_inverse runs the passive stage, where the plugin adds the fluid force of a forward solve,
    tau* = G_q - A_q q''* with q''* the acceleration that the present controls and applied
    forces give. Inverse dynamics needs the fluid force of the given acceleration q'',
    tau = G_q - A_q q'', and MuJoCo gives a plugin no way to tell mj_inverse from mj_forward, so
    mj_inverse alone misses the fluid's inertia (by A_q (q'' - q''*) where no constraint is
    active). This returns qfrc_inverse + tau* - tau, tau* read back as the plugin added it: the
    actuator and applied forces (qfrc_actuator + qfrc_applied + J^T xfrc_applied) under which
    the fluid's equations of motion, (M + A_q) q'' = forces + G_q, give q''. q'' is a
    continuous-time acceleration: discrete-time inverse dynamics (mjENBL_INVDISCRETE) is
    refused."""
    from hydro_plugin.engine.readback import evaluations, last_force

    if model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_INVDISCRETE:
        raise ValueError(
            "inverse_dynamics: discrete-time inverse dynamics (mjENBL_INVDISCRETE) is not "
            "supported with the fluid; clear the flag for the continuous-time inverse"
        )
    fluid = fluid_of(model, fluid)
    before = evaluations(data, fluid.instance)
    mujoco.mj_inverse(model, data)
    if evaluations(data, fluid.instance) == before:
        raise ValueError(
            "inverse_dynamics: mj_inverse ran without the fluid's force evaluation (springs "
            "and dampers are both disabled, so MuJoCo skips the passive stage)"
        )
    A_q, G_q = generalized_terms(model, data, fluid)
    tau = G_q - A_q @ data.qacc
    data.qfrc_inverse[:] += last_force(data, fluid.instance) - tau
    return data.qfrc_inverse.copy()
