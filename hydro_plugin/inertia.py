"""The fluid's inertia and velocity terms of a model's state, through the Python API.

The same kernel functions the engine plugin runs (:mod:`hydro_plugin.kernel`): sphere centres
and their Jacobian from MuJoCo, the fluid inertia A(P) and velocity force g (pair terms, the
many-body solve, walls), and their generalized forms; :func:`generalized_inertia` is M + A_q.
:mod:`hydro_plugin.state` builds energies and momenta on them and re-exports them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin import declaration, manybody_degree, support, user_warning
from hydro_plugin.declaration import DeclarationError, FluidModel
from hydro_plugin.kernel import (
    generalized,
    pair_terms,
    plugin_share,
    wall_manybody_terms,
    wall_terms,
)
from hydro_plugin.kernel.manybody import SOLVE_TOL
from hydro_plugin.kernel.near_field import corrected_terms, scratch_size
from hydro_plugin.kernel.walls import real_pair


def fluid_of(model: mujoco.MjModel, fluid: FluidModel | None = None) -> FluidModel:
    """`fluid`, or the model's only fluid declaration (read without the load-time warnings,
    which the model gave when its mjData was made)."""
    return fluid if fluid is not None else declaration.read(model, warn=False)


def check(model: mujoco.MjModel) -> FluidModel:
    """The model's fluid, after every check the plugin makes (raises DeclarationError)."""
    fluid = declaration.read(model)
    problem = support.unsupported(model)
    if problem is not None:
        raise DeclarationError(problem)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    return fluid


def positions(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """MuJoCo's position-dependent quantities and com velocities of data (what the fluid
    terms read: centres, Jacobians, M, cvel)."""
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
    """Raise DeclarationError if any two fluid spheres overlap (centre distance < R_i + R_j, or
    not a number). Spheres that touch are a valid state: the coefficients hold at contact."""
    for i, j in fluid.pairs:
        d = float(np.linalg.norm(centres[j] - centres[i]))
        a, b = fluid.spheres[i], fluid.spheres[j]
        if not d >= a.R + b.R:
            raise DeclarationError(
                f"fluid spheres '{a.name}' and '{b.name}' overlap: centre distance {d:.6g} < "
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
    (the bound on A's error above 10 x the tolerance, as the plugin warns)."""
    fluid = fluid_of(model, fluid)
    positions(model, data)
    J = centre_jacobian(model, data, fluid)
    V = J @ data.qvel
    n = len(fluid.spheres)
    A, g = np.zeros((3 * n, 3 * n)), np.zeros(3 * n)
    P = np.ascontiguousarray(sphere_centres(fluid, data)).ravel()
    table = fluid.exact_table()
    if fluid.walls:
        status = _wall_terms(fluid, P, V, A, g, table)
    elif fluid.manybody:  # variant exact, three or more spheres: the plugin's many-body solve
        status = _manybody_terms(fluid, P, V, A, g, table)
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
            user_warning.warn(message)
    # MuJoCo's own bias force carries the ballast's share of J' q' (the ballast is a body), so
    # the velocity-product force is that of the inertia the plugin adds, the ballast removed
    plugin_share(fluid.ballasts, True, centre_bias_acceleration(model, data, fluid), A, g)
    return J, V, A, g


_SCRATCH: dict[tuple[int, int], np.ndarray] = {}


def _cold_scratch(n: int, L: int) -> np.ndarray:
    """The many-body scratch for n spheres at degree L (kept per (n, L)), its warm start
    cleared: the result does not depend on earlier calls."""
    if (n, L) not in _SCRATCH:
        _SCRATCH[(n, L)] = np.zeros(int(scratch_size(n, L)))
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
            SOLVE_TOL, table,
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


def _manybody_terms(fluid: FluidModel, P, V, A, g, near) -> int:
    """kernel.near_field.corrected_terms at the fluid's degree L with its near field `near`
    (FluidModel.exact_table), as the plugin calls it, from a cold start
    (:func:`_cold_scratch`); raises FloatingPointError when the solve does not converge."""
    n, L = len(fluid.spheres), fluid.degree
    scratch = _cold_scratch(n, L)
    status = corrected_terms(fluid.rho, fluid.radii, P, V, L, A, g, scratch, SOLVE_TOL, near)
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
    """The full generalized inertia of bodies and fluid, (nv, nv): MuJoCo's M(q) plus
    J^T A(P) J less the part of the isolated added mass that ballasts carry, since M already
    holds the ballasts' mass (mjcf.schema). So this less mj_fullM is the fluid's J^T A J only
    for spheres without ballasts; with them, add the ballast masses (body_mass of the tagged
    bodies without geoms) back on their spheres' centre dofs."""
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
    positions(model, scratch)
    J = centre_jacobian(model, scratch, fluid)
    norms = np.linalg.norm(J, axis=0)
    # round-off of a centre on its anchor (x_c - x_anchor ~ 1e-16 |x|) is not motion
    floor = 1e-12 * max(1.0, float(np.abs(scratch.geom_xpos[fluid.geoms]).max(initial=0.0)))
    return np.flatnonzero(norms > floor)
