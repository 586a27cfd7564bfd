"""The engine plugin's compiled force evaluation and step check: ``compute`` and ``advance``.

``compute`` runs in MuJoCo's passive stage (``mj_passive``, inside ``mj_fwdVelocity``), before the
controls are turned into actuator forces. It does the exact coupled solve of docs/design.md:

1. sphere centres P (their geoms' ``geom_xpos``), the centre Jacobian J (``mj_jac``), V = J q'
   and, on rotating chains, the centres' velocity-product acceleration c = J' q' (``mj_jacDot``);
2. the kernel's fluid inertia A = A_0 + A(P) and velocity force g - A c, less the ballast that
   MuJoCo already carries (mjcf.schema), then A_q = J^T A J and G_q = J^T (g - A c);
3. every other smooth force f as MuJoCo is about to sum it: the control callback,
   ``mj_fwdActuation``, ``mj_rne`` (bias), the passive forces summed so far, ``qfrc_applied``
   and ``xfrc_applied``;
4. W, the matrix the integrator solves with (:mod:`hydro_plugin.engine.integrator`: M for RK4,
   M + h diag(B) for Euler, M - h D for the implicit ones), the solve (W + A_q) q''* = f + G_q
   and tau = G_q - A_q q''*, added to ``qfrc_passive`` and to ``qfrc_fluid`` (where users can
   read the fluid's force). While constraint rows exist (contacts, limits, equalities) the
   solve is the constrained one of :mod:`hydro_plugin.engine.constrained`, which makes MuJoCo's
   constraint solver act with the fluid's inertia too.

It also keeps a snapshot of the inputs it used (ctrl, qfrc_applied, xfrc_applied) and of the
state. ``advance`` (end of the step) compares the inputs the step was integrated with against
that snapshot. They differ when the controls were set between the passive stage and actuation,
as with ``mj_step1``/``mj_step2`` (dm_control's legacy stepping): the step then restores the
snapshot state and redoes itself with ``mj_step``, so it is exact. An RK4 model stepped by
``mj_step2`` (which integrates with Euler) is redone the same way. A mismatch that cannot be
redone raises.

Failures go through :func:`hydro_plugin.engine.access.fail` with a message from the instance
buffer (naming the joint, actuator, body or spheres): Python sees ``mujoco.FatalError``,
``mujoco.batch.Batch`` reports it per simulation, and a threaded ``mujoco.rollout`` ends that
trajectory with a NaN state while the others go on.
Everything is compiled with numba (``nogil``, cached); the physics is :mod:`hydro_plugin.kernel`.
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, njit, types

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine.constrained import constrained_solve
from hydro_plugin.engine.integrator import integrator_matrix
from hydro_plugin.engine.sphere_space import (
    sparse_jacobian,
    sparse_transpose_product,
    sphere_space_solve,
)
from hydro_plugin.kernel import (
    cholesky_solve,
    coupled_solve,
    deepest_overlap,
    generalized,
    lu_solve,
    manybody_terms,
    pair_terms,
    plugin_share,
    wall_terms,
)
from hydro_plugin.kernel.manybody import SOLVE_TOL
from hydro_plugin.kernel.walls import real_pair, wall_manybody_terms


@njit(**x.JIT)
def _bias_is_zero(ma, h):
    """Whether MuJoCo's bias force (mj_rne without acceleration) is exactly zero: with slide
    joints only there are no velocity-product terms, and gravity is off or zero."""
    if h[I.H_SLIDEONLY] == 0:
        return False
    if x.i32(ma + h[x.M_DISABLE]) & x.DSBL_GRAVITY:
        return True
    gravity = x.f64s(ma + h[I.H_GRAVITY], 3)
    return gravity[0] == 0.0 and gravity[1] == 0.0 and gravity[2] == 0.0


@njit(**x.JIT)
def _warn_if_closer(buf, h, radii, P, count):
    """Warn once per mjData (mju_warning; the run goes on) when the many-body system of `count`
    spheres (radii, centres P; with walls the 2^k n copies) has a pair whose convergence rate
    lam = max_i xi_i/R_i (exact.coaxial.limit_ratio, 1 at or inside contact) exceeds the rate
    stored at init, lam0 x 10^(1/(2L)) (manybody_degree.warning_rate): the error of A, the
    tolerance at qpos0 growing like (lam/lam0)^(2L), then exceeds 10 x the tolerance. The
    message names the pair with the largest rate (row manybody_degree.proximity_row)."""
    near = x.section(buf, h, I.S_PROXIMITY, 4)  # lam0, warning rate, first row, warned
    if near[3] != 0.0:
        return
    worst, wp, wq = 0.0, -1, -1
    for p in range(count):
        for q in range(p + 1, count):
            d2 = 0.0
            for k in range(3):
                d2 += (P[3 * q + k] - P[3 * p + k]) ** 2
            R1, R2 = radii[p], radii[q]
            lam = 1.0
            if d2 > (R1 + R2) ** 2:
                d = np.sqrt(d2)
                dd = d * d
                root = np.sqrt((dd - (R1 + R2) ** 2) * (dd - (R1 - R2) ** 2))
                xi1 = (dd + R1 * R1 - R2 * R2 - root) / (2.0 * d)
                xi2 = (dd + R2 * R2 - R1 * R1 - root) / (2.0 * d)
                lam = max(xi1 / R1, xi2 / R2, 0.0)
            if lam > worst:
                worst, wp, wq = lam, p, q
    if not worst > near[1]:
        return
    near[3] = 1.0
    n = h[I.H_N]
    c, s, t = (wp // n) ^ (wq // n), wp % n, wq % n
    npair = n * (n - 1) // 2
    if s == t:  # a sphere and its image in the walls of c
        row = (npair << h[I.H_WALL]) + (c - 1) * n + s
    else:  # sphere i and (the image in the walls of c of) sphere j
        i, j = min(s, t), max(s, t)
        row = c * npair + i * (n - 1) - i * (i - 1) // 2 + j - i - 1
    address = buf + 8 * h[x.S_MESSAGES] + I.MSG_WIDTH * (int(near[2]) + row)
    capi.call_one(h[x.F_WARNING], capi.voidptr(address))


@njit(**x.JIT)
def _wall_terms(d, buf, h, rho, radii, P, V, A, g, table):
    """kernel.wall_terms, or kernel.wall_manybody_terms at the instance's degree L (variant
    exact, three or more spheres and images), of the image system of the 2^k n copies in the
    instance's k walls, with its scratch; reports a failure and returns False."""
    n, nq, nv, nu = h[I.H_N], h[I.H_NQ], h[I.H_NV], h[I.H_NU]
    total = n << h[I.H_WALL]
    wall = x.section(buf, h, x.S_WALL, 6 * h[I.H_WALL])
    radii2 = x.section(buf, h, x.S_RADII2, total)
    P2 = x.section(buf, h, x.S_P2, 3 * total)
    V2 = x.section(buf, h, x.S_V2, 3 * total)
    A2 = x.block(buf, h, x.S_A2, 0, 3 * total, 3 * total)
    g2 = x.section(buf, h, x.S_G2, 3 * total)
    converged = True
    if h[I.H_DEGREE] == 0:
        status = wall_terms(rho, h[I.H_VARIANT], radii, P, V, A, g, table, wall, radii2, P2, V2,
                            A2, g2)  # fmt: skip
    else:
        scratch = x.whole(buf, h, x.S_MANYBODY)
        scratch[3] = 0.0  # the kernel leaves the sweeps here, -1 when the solve failed
        status = wall_manybody_terms(rho, radii, P, V, h[I.H_DEGREE], A, g, wall, radii2, P2,
                                     V2, A2, g2, scratch, SOLVE_TOL)  # fmt: skip
        converged = scratch[3] >= 0.0
    npair = n * (n - 1) // 2
    for kind in range(2):
        if kind == 1:
            status = deepest_overlap(radii2, P2)
        if status >= 0 and (converged or kind == 1):
            real = real_pair(status, n, total)
            if real >= 0:
                x.fail(d, buf, h, nq + nv + nu + kind * npair + real)
            else:
                x.fail(d, buf, h, x.generic(h, x.G_WALL_OVERLAP if kind else x.G_WALL_COINCIDENT))
            return False
    if not converged:
        x.fail(d, buf, h, x.generic(h, x.G_MANYBODY_NOT_CONVERGED))
        return False
    if h[I.H_DEGREE] != 0:
        _warn_if_closer(buf, h, radii2, P2, total)
    return True


@njit(**x.JIT)
def _free_terms(buf, h, rho, radii, P, V, A, g, table):
    """A and g without a wall: kernel.pair_terms, or kernel.manybody_terms at the instance's
    degree L (variant exact, three or more spheres). The message row of a failure, or -1:
    coincident centres name their pair; a many-body solve that did not converge names the
    pair that overlaps too deep if one does, else says the spheres are too close for L."""
    base = h[I.H_NQ] + h[I.H_NV] + h[I.H_NU]
    if h[I.H_DEGREE] == 0:
        status = pair_terms(rho, h[I.H_VARIANT], radii, P, V, A, g, table)
        return base + status if status >= 0 else -1
    scratch = x.whole(buf, h, x.S_MANYBODY)
    scratch[3] = 0.0  # the kernel leaves the sweeps here, -1 when the solve failed
    status = manybody_terms(rho, radii, P, V, h[I.H_DEGREE], A, g, scratch, SOLVE_TOL)
    if status < 0:
        _warn_if_closer(buf, h, radii, P, h[I.H_N])
        return -1
    if scratch[3] >= 0.0:
        return base + status
    overlap = deepest_overlap(radii, P)
    if overlap >= 0:
        n = h[I.H_N]
        return base + n * (n - 1) // 2 + overlap
    return x.generic(h, x.G_MANYBODY_NOT_CONVERGED)


@njit(**x.JIT)
def _any_nonzero(a):
    nonzero = False
    for k in range(a.shape[0]):  # branch-free: it vectorizes
        nonzero |= a[k] != 0.0
    return nonzero


@njit(**x.JIT)
def _dense_jacobian(m, d, buf, h, J, qvel, V, c):
    """The centre Jacobian J (3n, nv) (once per mjData where it is constant), V = J q' and, on
    rotating chains, c = J' q' (``mj_jac``, ``mj_jacDot``)."""
    da = capi.address_of(d)
    n, nv = h[I.H_N], h[I.H_NV]
    geoms = carray(capi.voidptr(buf + 8 * h[x.S_GEOMS]), n, np.int64)
    bodies = carray(capi.voidptr(buf + 8 * h[x.S_BODIES]), n, np.int64)
    geom_xpos_address = x.i64(da + h[x.D_GEOM_XPOS])
    if h[I.H_JREADY] == 0 or h[I.H_CONSTJ] == 0:
        for s in range(n):
            row = J[3 * s : 3 * s + 3]
            capi.call_jac(
                h[x.F_JAC], m, d, capi.voidptr(row.ctypes.data), capi.voidptr(0),
                capi.voidptr(geom_xpos_address + 24 * geoms[s]), np.int32(bodies[s]),
            )  # fmt: skip
    h[I.H_JREADY] = 1
    for r in range(3 * n):
        acc = 0.0
        for a in range(nv):
            acc += J[r, a] * qvel[a]
        V[r] = acc
    if h[I.H_CONSTJ] == 0:  # a rotating chain: the centres' velocity-product acceleration
        Jdot = x.block(buf, h, x.S_JDOT, 0, 3, nv)
        for s in range(n):
            capi.call_jac(
                h[x.F_JACDOT], m, d, capi.voidptr(Jdot.ctypes.data), capi.voidptr(0),
                capi.voidptr(geom_xpos_address + 24 * geoms[s]), np.int32(bodies[s]),
            )  # fmt: skip
            for k in range(3):
                acc = 0.0
                for a in range(nv):
                    acc += Jdot[k, a] * qvel[a]
                c[3 * s + k] = acc


@njit(**x.JIT)
def _evaluate(m, d, buf, h):
    """The fluid force of one evaluation (steps 1-4 of the module docstring)."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    n, nv, nq, nu, nbody = h[I.H_N], h[I.H_NV], h[I.H_NQ], h[I.H_NU], h[I.H_NBODY]
    integrator = x.i32(ma + h[x.M_INTEGRATOR])
    if not 0 <= integrator < 4:
        x.fail(d, buf, h, x.generic(h, x.G_INTEGRATOR_0 + 4))
        return
    if x.i32(ma + h[x.M_ENABLE]) & x.ENBL_SLEEP:
        x.fail(d, buf, h, x.generic(h, x.G_SLEEP))
        return
    qpos = x.f64s(x.i64(da + h[x.D_QPOS]), nq)
    qvel = x.f64s(x.i64(da + h[x.D_QVEL]), nv)
    bad = x.first_nonfinite(qpos)
    if bad >= 0:
        x.fail(d, buf, h, bad)
        return
    bad = x.first_nonfinite(qvel)
    if bad >= 0:
        x.fail(d, buf, h, nq + bad)
        return

    geoms = carray(capi.voidptr(buf + 8 * h[x.S_GEOMS]), n, np.int64)
    rho = x.f64(buf + 8 * h[x.S_RHO])
    P = x.section(buf, h, x.S_P, 3 * n)
    V = x.section(buf, h, x.S_V, 3 * n)
    g = x.section(buf, h, x.S_G, 3 * n)
    A = x.block(buf, h, x.S_A, 0, 3 * n, 3 * n)
    J = x.block(buf, h, x.S_J, 0, 3 * n, nv)
    A_q = x.block(buf, h, x.S_A_Q, 0, nv, nv)
    M = x.block(buf, h, x.S_M, 0, nv, nv)
    G_q = x.section(buf, h, x.S_G_Q, nv)
    bias = x.section(buf, h, x.S_BIAS, nv)
    f = x.section(buf, h, x.S_F, nv)
    xfrc = x.section(buf, h, x.S_XFRC, nv)
    qacc = x.section(buf, h, x.S_QACC, nv)
    tau = x.section(buf, h, x.S_TAU, nv)

    # 1. centres, Jacobian, sphere velocities
    geom_xpos_address = x.i64(da + h[x.D_GEOM_XPOS])
    geom_size = x.i64(ma + h[x.M_GEOM_SIZE])
    radii = x.section(buf, h, x.S_RADII, n)
    for s in range(n):
        centre = geom_xpos_address + 24 * geoms[s]
        for k in range(3):
            P[3 * s + k] = x.f64(centre + 8 * k)
        radii[s] = x.f64(geom_size + 24 * geoms[s])
    nefc = x.i32(da + h[I.H_NEFC])
    sphere_space = (
        h[I.H_TREES] != 0
        and nefc == 0
        and (integrator == x.EULER or integrator == x.RK4 or h[I.H_TREES_IMPLICIT] != 0)
    )
    c = x.section(buf, h, x.S_C, 3 * n)
    if sphere_space:
        sparse_jacobian(m, d, buf, h, h[I.H_CONSTJ] == 0)
    else:
        _dense_jacobian(m, d, buf, h, J, qvel, V, c)
    # 2. kernel: A(P), g, and their generalized forms
    npair = n * (n - 1) // 2
    table = x.f64s(buf + 8 * h[x.S_EXACT], h[x.S_EXACT + 1] - h[x.S_EXACT])
    if h[I.H_WALL] != 0:
        if not _wall_terms(d, buf, h, rho, radii, P, V, A, g, table):
            return
    else:
        row = _free_terms(buf, h, rho, radii, P, V, A, g, table)
        if row >= 0:
            x.fail(d, buf, h, row)
            return
        status = deepest_overlap(radii, P)
        if status >= 0:
            x.fail(d, buf, h, nq + nv + nu + npair + status)
            return
    plugin_share(x.section(buf, h, x.S_BALLAST, n), h[I.H_CONSTJ] == 0, c, A, g)
    if sphere_space:
        G_q[:] = 0.0
        sparse_transpose_product(buf, h, g, 1.0, G_q)
    else:
        generalized(J, A, g, A_q, G_q)

    # 3. every other smooth force
    control = x.i64(h[I.H_CONTROL])
    if control != 0:
        capi.call_generic(control, m, d)
    ctrl = x.f64s(x.i64(da + h[x.D_CTRL]), nu)
    bad = x.first_nonfinite(ctrl)
    if bad >= 0:
        x.fail(d, buf, h, nq + nv + bad)
        return
    capi.call_generic(h[x.F_ACT], m, d)
    if _bias_is_zero(ma, h):
        bias[:] = 0.0
    else:
        capi.call_rne(h[x.F_RNE], m, d, np.int32(0), capi.voidptr(bias.ctypes.data))
    passive = x.f64s(x.i64(da + h[x.D_PASSIVE]), nv)
    actuator = x.f64s(x.i64(da + h[x.D_ACTUATOR]), nv)
    applied = x.f64s(x.i64(da + h[x.D_APPLIED]), nv)
    bad = x.first_nonfinite(applied)
    if bad >= 0:
        x.fail(d, buf, h, nq + nv + nu + 2 * npair + bad)
        return
    for a in range(nv):
        f[a] = passive[a] + actuator[a] + applied[a] - bias[a]
    xfrc_address = x.i64(da + h[x.D_XFRC])
    xfrc_applied = x.f64s(xfrc_address, 6 * nbody)
    bad = x.first_nonfinite(xfrc_applied)
    if bad >= 0:
        x.fail(d, buf, h, nq + nv + nu + 2 * npair + nv + bad // 6)
        return
    xipos = x.i64(da + h[x.D_XIPOS])
    for body in range(nbody if _any_nonzero(xfrc_applied) else 0):
        nonzero = False
        for k in range(6):
            if xfrc_applied[6 * body + k] != 0.0:
                nonzero = True
        if nonzero:
            xfrc[:] = 0.0
            capi.call_apply_ft(
                h[x.F_APPLYFT], m, d, capi.voidptr(xfrc_address + 48 * body),
                capi.voidptr(xfrc_address + 48 * body + 24), capi.voidptr(xipos + 24 * body),
                np.int32(body), capi.voidptr(xfrc.ctypes.data),
            )  # fmt: skip
            for a in range(nv):
                f[a] += xfrc[a]

    # 4. the integrator's matrix W, the coupled (and constrained) solve, the fluid force
    if sphere_space:
        if not sphere_space_solve(m, d, buf, h, integrator, A, G_q, f, tau):
            x.fail(d, buf, h, x.generic(h, x.G_NOT_PD))
            return
    elif nefc == 0:
        symmetric = integrator_matrix(m, d, buf, h, M, integrator)
        piv = x.section(buf, h, x.S_PIV, nv)
        if not coupled_solve(M, A_q, f, G_q, qacc, tau, symmetric, piv):
            x.fail(d, buf, h, x.generic(h, x.G_NOT_PD))
            return
    else:
        W = x.block(buf, h, x.S_W, 0, nv, nv)
        symmetric = integrator_matrix(m, d, buf, h, W, integrator)
        status = constrained_solve(m, d, buf, h, W, symmetric, A_q, f, G_q, tau)
        if status >= 0:
            x.fail(d, buf, h, x.generic(h, status))
            return
    if x.first_nonfinite(tau) >= 0:
        x.fail(d, buf, h, x.generic(h, x.G_NONFINITE))
        return
    fluid = x.f64s(x.i64(da + h[x.D_FLUID]), nv)
    for a in range(nv):
        passive[a] += tau[a]
        fluid[a] += tau[a]

    # snapshot of the inputs and the state this evaluation used
    x.section(buf, h, x.S_SNAP_CTRL, nu)[:] = ctrl
    x.section(buf, h, x.S_SNAP_APPLIED, nv)[:] = applied
    x.section(buf, h, x.S_SNAP_XFRC, 6 * nbody)[:] = xfrc_applied
    x.section(buf, h, x.S_SNAP_TIME, 1)[0] = x.f64(da + h[I.H_TIME])
    _state(m, d, buf, h, True)
    h[I.H_SNAP] = 1


@njit(**x.JIT)
def _state(m, d, buf, h, save):
    """Save (or restore) the snapshot state: qpos, qvel, act and time, or mjSTATE_FULLPHYSICS."""
    state = x.section(buf, h, x.S_SNAP_STATE, h[I.H_NSTATE])
    if h[I.H_FULLSNAP]:
        function = h[x.F_GETSTATE] if save else h[x.F_SETSTATE]
        capi.call_state(function, m, d, capi.voidptr(state.ctypes.data), np.int32(x.FULLPHYSICS))
        return
    da = capi.address_of(d)
    nq, nv, na = h[I.H_NQ], h[I.H_NV], h[I.H_NA]
    parts = (
        (x.f64s(x.i64(da + h[x.D_QPOS]), nq), 0),
        (x.f64s(x.i64(da + h[x.D_QVEL]), nv), nq),
        (x.f64s(x.i64(da + h[x.D_ACT]), na), nq + nv),
    )
    for live, start in parts:
        for k in range(live.shape[0]):
            if save:
                state[start + k] = live[k]
            else:
                live[k] = state[start + k]
    if not save:
        x.f64s(da + h[I.H_TIME], 1)[0] = x.section(buf, h, x.S_SNAP_TIME, 1)[0]


@njit(**x.JIT)
def _step_start(m, d, buf, h):
    """Recover the state an ``mj_step2`` step started from, out of the integrated one, and tell
    whether it differs from the snapshot (the state was written between the evaluation and the
    step, as in ``d.qvel[:] = v; mj_step2``). The step made q'+ = q' + h q'' with q'' solving
    W q'' = qfrc_smooth + qfrc_constraint (Euler's W for an RK4 model, which mj_step2 steps
    with Euler), then q+ = q (+) h q'+."""
    da = capi.address_of(d)
    nq, nv = h[I.H_NQ], h[I.H_NV]
    M = x.block(buf, h, x.S_M, 0, nv, nv)
    qacc = x.section(buf, h, x.S_QACC, nv)
    integrator = x.i32(capi.address_of(m) + h[x.M_INTEGRATOR])
    symmetric = integrator_matrix(m, d, buf, h, M, x.EULER if integrator == x.RK4 else integrator)
    smooth = x.f64s(x.i64(da + h[x.D_SMOOTH]), nv)
    constraint = x.f64s(x.i64(da + h[x.D_CONSTRAINT]), nv)
    for a in range(nv):
        qacc[a] = smooth[a] + constraint[a]
    piv = x.section(buf, h, x.S_PIV, nv)
    if not (cholesky_solve(M, qacc) if symmetric else lu_solve(M, qacc, piv)):
        return False
    step = x.f64(capi.address_of(m) + h[x.M_TIMESTEP])
    qpos = x.f64s(x.i64(da + h[x.D_QPOS]), nq)
    qvel = x.f64s(x.i64(da + h[x.D_QVEL]), nv)
    start_qpos = x.section(buf, h, x.S_RECON_QPOS, nq)
    start_qvel = x.section(buf, h, x.S_RECON_QVEL, nv)
    start_qpos[:] = qpos
    capi.call_integrate_pos(
        h[x.F_INTEGRATE_POS], m, capi.voidptr(start_qpos.ctypes.data),
        capi.voidptr(qvel.ctypes.data), -step,
    )  # fmt: skip
    for a in range(nv):
        start_qvel[a] = qvel[a] - step * qacc[a]
    state = x.section(buf, h, x.S_SNAP_STATE, h[I.H_NSTATE])
    offset = 1 if h[I.H_FULLSNAP] else 0  # mjSTATE_FULLPHYSICS starts with the time
    # written unless within round-off of the snapshot (a non-finite state counts as written,
    # so MuJoCo's own guard sees it in the redone step)
    for k in range(nq):
        if not abs(start_qpos[k] - state[offset + k]) <= 1e-9 * (1.0 + abs(state[offset + k])):
            return True
    for a in range(nv):
        v = state[offset + nq + a]
        if not abs(start_qvel[a] - v) <= 1e-9 * (1.0 + abs(v)):
            return True
    return False


@cfunc(types.void(types.voidptr, types.voidptr, types.int32, types.int32), **x.JIT)
def compute(m, d, instance, capability):
    """mjpPlugin.compute: the fluid force, added to qfrc_passive and qfrc_fluid."""
    buf = x.buffer(d, instance)
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    h[I.H_NCALLS] += 1
    if h[I.H_STATUS] >= 0:
        x.fail(d, buf, h, h[I.H_STATUS])
        return
    _evaluate(m, d, buf, h)


@njit(**x.JIT)
def _differs(now, then):
    differs = False
    for k in range(now.shape[0]):  # branch-free: it vectorizes
        differs |= now[k] != then[k]
    return differs


@njit(**x.JIT)
def _inputs_changed(d, buf, h):
    """Whether ctrl, qfrc_applied or xfrc_applied differ from the last evaluation's snapshot."""
    da = capi.address_of(d)
    nu, nv, nbody = h[I.H_NU], h[I.H_NV], h[I.H_NBODY]
    return (
        _differs(x.f64s(x.i64(da + h[x.D_CTRL]), nu), x.section(buf, h, x.S_SNAP_CTRL, nu))
        or _differs(x.f64s(x.i64(da + h[x.D_APPLIED]), nv), x.section(buf, h, x.S_SNAP_APPLIED, nv))
        or _differs(
            x.f64s(x.i64(da + h[x.D_XFRC]), 6 * nbody),
            x.section(buf, h, x.S_SNAP_XFRC, 6 * nbody),
        )
    )


@cfunc(types.void(types.voidptr, types.voidptr, types.int32), **x.JIT)
def advance(m, d, instance):
    """mjpPlugin.advance (end of each step): redo the step if its inputs changed after compute."""
    buf = x.buffer(d, instance)
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    if h[I.H_FAILED] != 0:
        da = capi.address_of(d)
        x.f64s(x.i64(da + h[x.D_QPOS]), h[I.H_NQ])[:] = np.nan
        x.f64s(x.i64(da + h[x.D_QVEL]), h[I.H_NV])[:] = np.nan
        h[I.H_FAILED] = 0
        h[I.H_SNAP] = 0
        return
    if h[I.H_STATUS] >= 0:
        return
    if h[I.H_SNAP] == 0:
        x.fail(d, buf, h, x.generic(h, x.G_NO_PASSIVE))
        return
    ma = capi.address_of(m)
    da = capi.address_of(d)
    step = x.f64(ma + h[x.M_TIMESTEP])
    now = x.f64(da + h[I.H_TIME])
    at_start = x.section(buf, h, x.S_SNAP_TIME, 1)[0] < now - 0.5 * step
    rk4_by_euler = x.i32(ma + h[x.M_INTEGRATOR]) == x.RK4 and at_start
    changed = _inputs_changed(d, buf, h)
    h[I.H_SNAP] = 0
    if not (changed or rk4_by_euler):
        return
    if h[I.H_REDO] != 0 or not at_start:
        x.fail(d, buf, h, x.generic(h, x.G_INPUTS_CHANGED))
        return
    # the step was integrated with a force computed for other inputs: redo it exactly, from the
    # state it started from (the snapshot, unless the state was written after the evaluation)
    written = _step_start(m, d, buf, h)
    _state(m, d, buf, h, False)
    if written:
        nq, nv = h[I.H_NQ], h[I.H_NV]
        x.f64s(x.i64(da + h[x.D_QPOS]), nq)[:] = x.section(buf, h, x.S_RECON_QPOS, nq)
        x.f64s(x.i64(da + h[x.D_QVEL]), nv)[:] = x.section(buf, h, x.S_RECON_QVEL, nv)
    h[I.H_REDO] = 1
    capi.call_generic(h[x.F_STEP], m, d)
    h[I.H_REDO] = 0


@njit(**x.JIT)
def compiled_layout_key():
    """access.LAYOUT_KEY as it was when this module's compiled code was made."""
    return x.LAYOUT_KEY
