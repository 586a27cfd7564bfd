"""Mechanical state of a model with the fluid: generalized inertia, momentum, energy, initial state.

All quantities include the fluid: the generalized inertia is M + A_q (MuJoCo's mass matrix plus
the configuration-dependent fluid inertia), the kinetic energy is that of the Lamb Lagrangian
(Eqs. 3, 5, 9, 12, 15), the potential energy that of the joint springs (Eq. 7). The fluid terms
come from the same kernel functions the engine plugin runs (:mod:`hydro_plugin.kernel`).
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np

from hydro_plugin import declaration, manybody_degree
from hydro_plugin.declaration import DeclarationError, FluidModel
from hydro_plugin.kernel import (
    generalized,
    manybody_scratch,
    manybody_terms,
    pair_terms,
    plugin_share,
    wall_manybody_terms,
    wall_terms,
)
from hydro_plugin.kernel.manybody import SOLVE_TOL
from hydro_plugin.kernel.walls import real_pair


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
    inertia that the plugin adds to MuJoCo's, A = A_0 + A(P) less the ballast (3n, 3n), and the
    fluid's velocity force on the centres, g = -(dA/dt) V + dT/dP - A J' q' (3n), with the
    same A (MuJoCo's bias force already holds the ballast's -m_b J' q'). With the many-body
    solve, a RuntimeWarning when spheres are closer than the degree L chosen at qpos0 allows
    (the estimated error of A above 10 x the tolerance, as the plugin warns)."""
    fluid = fluid_of(model, fluid)
    _positions(model, data)
    J = centre_jacobian(model, data, fluid)
    V = J @ data.qvel
    n = len(fluid.spheres)
    A, g = np.zeros((3 * n, 3 * n)), np.zeros(3 * n)
    P = np.ascontiguousarray(sphere_centres(fluid, data)).ravel()
    table = fluid.exact_table()
    if fluid.walls:
        status = _wall_terms(fluid, P, V, A, g, table)
    elif fluid.manybody:  # variant exact, three or more spheres: the plugin's many-body solve
        status = _manybody_terms(fluid, P, V, A, g)
    else:
        status = pair_terms(fluid.rho, fluid.variant_code, fluid.radii, P, V, A, g, table)
    if status >= 0:
        i, j = fluid.pairs[status]
        raise FloatingPointError(
            f"fluid spheres '{fluid.spheres[i].name}' and '{fluid.spheres[j].name}' have "
            f"coincident centres; the line of centres is undefined"
        )
    if fluid.manybody:  # the plugin's proximity warning (manybody_degree.proximity_warning)
        view = declaration.ModelView(model._address)
        message = manybody_degree.proximity_warning(view, fluid, P.reshape(-1, 3))
        if message is not None:
            warnings.warn(message, RuntimeWarning, stacklevel=2)
    # MuJoCo's own bias force carries the ballast's share of J' q' (the ballast is a body), so
    # the velocity-product force is that of the inertia the plugin adds, the ballast removed
    plugin_share(fluid.ballasts, True, centre_bias_acceleration(model, data, fluid), A, g)
    return J, V, A, g


_SCRATCH: dict[tuple[int, int], np.ndarray] = {}


def _cold_scratch(n: int, L: int) -> np.ndarray:
    """The many-body scratch for n spheres at degree L (kept per (n, L)), its warm start
    cleared: the result does not depend on earlier calls."""
    if (n, L) not in _SCRATCH:
        _SCRATCH[(n, L)] = manybody_scratch(n, L)
    scratch = _SCRATCH[(n, L)]
    scratch[2] = scratch[3] = 0.0  # no solution kept: start from the isolated spheres
    return scratch


def _wall_terms(fluid: FluidModel, P, V, A, g, table) -> int:
    """kernel.wall_terms, or kernel.wall_manybody_terms at the fluid's degree L, of the image
    system in the fluid's walls, as the plugin calls them (cold start); the status of a pair
    of real spheres, else raises FloatingPointError (a centre on a wall plane, or a solve that
    did not converge)."""
    n, total, L = len(fluid.spheres), fluid.copies, fluid.degree
    radii2, P2, V2, g2 = (np.zeros(k * total) for k in (1, 3, 3, 3))
    A2 = np.zeros((3 * total, 3 * total))
    if fluid.manybody:
        scratch = _cold_scratch(total, L)
        status = wall_manybody_terms(
            fluid.rho, fluid.radii, P, V, L, A, g, fluid.wall, radii2, P2, V2, A2, g2, scratch,
            SOLVE_TOL,
        )  # fmt: skip
        if status >= 0 and scratch[3] < 0:
            raise FloatingPointError(
                f"the many-body solve (variant 'exact', degree L = {L}) of the spheres and their "
                f"images in the walls did not converge: spheres too close to each other or to a "
                f"wall for that degree"
            )
    else:
        status = wall_terms(
            fluid.rho, fluid.variant_code, fluid.radii, P, V, A, g, table, fluid.wall, radii2,
            P2, V2, A2, g2,
        )  # fmt: skip
    if status >= 0:
        real = int(real_pair(status, n, total))
        if real < 0:
            raise FloatingPointError("a fluid sphere's centre is on a wall plane")
        return real
    return -1


def _manybody_terms(fluid: FluidModel, P, V, A, g) -> int:
    """kernel.manybody_terms at the fluid's degree L, as the plugin calls it, from a cold start
    (:func:`_cold_scratch`); raises FloatingPointError when the solve does not converge."""
    n, L = len(fluid.spheres), fluid.degree
    scratch = _cold_scratch(n, L)
    status = manybody_terms(fluid.rho, fluid.radii, P, V, L, A, g, scratch, SOLVE_TOL)
    if status >= 0 and scratch[3] < 0:
        raise FloatingPointError(
            f"the many-body solve (variant 'exact', degree L = {L}) did not converge: spheres "
            f"too close for that degree"
        )
    return status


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


def sphere_dofs(
    model: mujoco.MjModel, fluid: FluidModel | None = None, data: mujoco.MjData | None = None
) -> np.ndarray:
    """Indices of the dofs that move a fluid sphere centre: the nonzero columns of the centre
    Jacobian J at the configuration of `data` (default: qpos0).

    Any joint type: a slide or hinge whose motion carries a centre, the translations of a free
    joint, and its rotations (or a ball joint's) only when a centre lies off their anchor; a
    sphere turning about its own centre moves no fluid, so such dofs are not sphere dofs."""
    fluid = fluid_of(model, fluid)
    scratch = mujoco.MjData(model)
    if data is not None:
        scratch.qpos[:] = data.qpos
    _positions(model, scratch)
    J = centre_jacobian(model, scratch, fluid)
    norms = np.linalg.norm(J, axis=0)
    # round-off of a centre on its anchor (x_c - x_anchor ~ 1e-16 |x|) is not motion
    floor = 1e-12 * max(1.0, float(np.abs(scratch.geom_xpos[fluid.geoms]).max(initial=0.0)))
    return np.flatnonzero(norms > floor)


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
    if model.opt.disableflags & passive_off != passive_off:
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
    _positions(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    spheres = sphere_dofs(model, fluid, data)
    if spheres.size == 0:
        return
    inertia = generalized_inertia(model, data, fluid)
    others = np.setdiff1d(np.arange(model.nv), spheres)
    data.qvel[spheres] = -np.linalg.solve(
        inertia[np.ix_(spheres, spheres)], inertia[np.ix_(spheres, others)] @ data.qvel[others]
    )
