"""The engine plugin's compiled force evaluation, ``compute``.

``compute`` runs in MuJoCo's passive stage (``mj_passive``, inside ``mj_fwdVelocity``), before the
controls are turned into actuator forces. It does the exact coupled solve of docs/design.md:

1. sphere centres P (their geoms' ``geom_xpos``), the centre Jacobian J (``mj_jac``), V = J q'
   and, on rotating chains, the centres' velocity-product acceleration c = J' q' (``mj_jacDot``);
2. the kernel's fluid inertia A = A_0 + A(P) and velocity force g - A c, less the ballast that
   MuJoCo already carries (mjcf.schema), then A_q = J^T A J and G_q = J^T (g - A c);
3. every other smooth force f as MuJoCo is about to sum it: the control callback, the actuator
   forces (:mod:`hydro_plugin.engine.actuation`), the bias (``mj_rne``, and ``mj_tendonBias`` for
   tendon armature), the passive forces summed
   so far, ``qfrc_applied`` and ``xfrc_applied``;
4. W, the matrix the integrator solves with (:mod:`hydro_plugin.engine.integrator`: M for RK4,
   M + h diag(B) for Euler, M - h D for the implicit ones), the solve (W + A_q) q''* = f + G_q
   and tau = G_q - A_q q''*, added to ``qfrc_passive`` and to ``qfrc_fluid`` (where users can
   read the fluid's force). While constraint rows exist (contacts, limits, equalities) the
   solve is the constrained one of :mod:`hydro_plugin.engine.constrained`, which makes MuJoCo's
   constraint solver act with the fluid's inertia too. On slide-only models under Euler or RK4,
   W is fixed and the solve goes through J's nonzero rows (:mod:`hydro_plugin.engine.fixed_solve`).

It also keeps a snapshot of the inputs it used (ctrl, qfrc_applied, xfrc_applied) and of the
state, for the step check of :mod:`hydro_plugin.engine.stepping` (``advance``).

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
from hydro_plugin.engine.actuation import actuator_forces
from hydro_plugin.engine.constrained import constrained_solve
from hydro_plugin.engine.fixed_solve import fixed_solve, prepare
from hydro_plugin.engine.integrator import integrator_matrix
from hydro_plugin.engine.model_checks import (
    ballast,
    declaration_changed,
    free_centre_moved,
    not_a_sphere,
    not_pd_row,
    radius_changed,
    radius_invalid,
    wall_moved,
)
from hydro_plugin.engine.sphere_space import (
    sparse_jacobian,
    sparse_transpose_product,
    sphere_space_solve,
)
from hydro_plugin.engine.stepping import (
    SNAP_STALE_START,
    SNAP_TAKEN,
    keeps_step_start,
    save_state,
)
from hydro_plugin.engine.terms import free_terms, wall_terms_of
from hydro_plugin.kernel import (
    coupled_solve,
    deepest_overlap,
    generalized_of,
    jacobian_nonzeros,
    plugin_share,
)
from hydro_plugin.kernel.jit import inline

S_JNZ = I.S["jnz"]


@inline
def _bias_is_zero(ma, h):
    """Whether MuJoCo's bias force (mj_rne without acceleration, plus mj_tendonBias) is exactly
    zero: with slide joints only there are no velocity-product terms (H_SLIDEONLY also
    excludes tendons, whose armature adds one), and gravity is off or zero."""
    if h[I.H_SLIDEONLY] == 0:
        return False
    if x.i32(ma + h[x.M_DISABLE]) & x.DSBL_GRAVITY:
        return True
    gravity = x.f64s(ma + h[I.H_GRAVITY], 3)
    return gravity[0] == 0.0 and gravity[1] == 0.0 and gravity[2] == 0.0


@inline
def _any_nonzero(a):
    nonzero = False
    for k in range(a.shape[0]):  # branch-free: it vectorizes
        nonzero |= a[k] != 0.0
    return nonzero


@inline
def _dense_jacobian(m, d, buf, h, J, qvel, V, c):
    """The centre Jacobian J (3n, nv) and its nonzeros (once per mjData where it is constant),
    V = J q' and, on rotating chains, c = J' q' (``mj_jac``, ``mj_jacDot``)."""
    da = capi.address_of(d)
    n, nv = h[I.H_N], h[I.H_NV]
    geoms = carray(capi.voidptr(buf + 8 * h[x.S_GEOMS]), n, np.int64)
    bodies = carray(capi.voidptr(buf + 8 * h[x.S_BODIES]), n, np.int64)
    geom_xpos_address = x.i64(da + h[x.D_GEOM_XPOS])
    nz = x.whole(buf, h, S_JNZ)
    kept = h[I.H_JREADY] != 0 and h[I.H_CONSTJ] != 0
    if not kept or x.axes_moved(d, buf, h):  # (a kept J: have its slide axes moved?)
        for s in range(n):
            row = J[3 * s : 3 * s + 3]
            capi.call_jac(
                h[x.F_JAC], m, d, capi.voidptr(row.ctypes.data), capi.voidptr(0),
                capi.voidptr(geom_xpos_address + 24 * geoms[s]), np.int32(bodies[s]),
            )  # fmt: skip
        h[I.H_JNZ] = jacobian_nonzeros(J, nz)
        h[I.H_WREADY] = 0  # engine/fixed_solve.py builds from these nonzeros
        x.axes_forget(buf, h)
        for p in range(h[I.H_JNZ] if h[I.H_CONSTJ] != 0 else 0):
            x.axes_keep(m, d, buf, h, int(nz[3 * p + 1]))
    h[I.H_JREADY] = 1
    V[:] = 0.0
    for p in range(h[I.H_JNZ]):
        V[int(nz[3 * p])] += nz[3 * p + 2] * qvel[int(nz[3 * p + 1])]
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
def _evaluate(m, d, buf):
    """The fluid force of one evaluation (steps 1-4 of the module docstring).

    The header view ``h`` is made here, not passed in: numba increfs and decrefs an array
    argument through calls into its runtime (kernel/jit.py), at every exit of this large
    function, whereas a view made here is known to own no memory and costs nothing."""
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    ma = capi.address_of(m)
    da = capi.address_of(d)
    n, nv, nq, nu, nbody = h[I.H_N], h[I.H_NV], h[I.H_NQ], h[I.H_NU], h[I.H_NBODY]
    integrator = x.i32(ma + h[x.M_INTEGRATOR])
    if not 0 <= integrator < 4:  # Euler, RK4, implicit, implicitfast
        known = 0 <= integrator < x.NINTEGRATOR
        row = x.G_INTEGRATOR_0 + integrator if known else x.G_INTEGRATOR_OTHER
        x.fail(d, buf, h, x.generic(h, row))
        return
    if x.i32(ma + h[x.M_ENABLE]) & x.ENBL_SLEEP:
        x.fail(d, buf, h, x.generic(h, x.G_SLEEP))
        return
    row = declaration_changed(ma, buf, h)
    if row >= 0:
        x.fail(d, buf, h, row)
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
    row = radius_invalid(h, radii)
    if row < 0:
        row = not_a_sphere(ma, buf, h)
    if row < 0:
        row = radius_changed(h, buf, radii)
    if row >= 0:
        x.fail(d, buf, h, row)
        return
    free_centres = x.i64(buf + 8 * h[x.S_FREE_CENTRES])  # (their count)
    if h[I.H_CONSTJ] != 0 and free_centres > 0 and free_centre_moved(d, buf, h):
        h[I.H_CONSTJ] = 0  # for good, on this mjData: J, and J' q', at every evaluation
        h[I.H_JREADY] = 0
        h[I.H_JSREADY] = 0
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
        row = wall_moved(ma, buf, h)
        if row >= 0:
            x.fail(d, buf, h, row)
            return
        if not wall_terms_of(d, buf, h, rho, radii, P, V, A, g, table):
            return
    else:
        row = free_terms(buf, h, rho, radii, P, V, A, g, table)
        if row >= 0:
            x.fail(d, buf, h, row)
            return
        status = deepest_overlap(radii, P)
        if status >= 0:
            x.fail(d, buf, h, nq + nv + nu + npair + status)
            return
    row = ballast(ma, da, buf, h, radii)
    if row >= 0:
        x.fail(d, buf, h, row)
        return
    plugin_share(x.section(buf, h, x.S_BALLAST, n), h[I.H_CONSTJ] == 0, c, A, g)
    fixed = not sphere_space and prepare(m, d, buf, h, integrator, nefc)
    if sphere_space:
        G_q[:] = 0.0
        sparse_transpose_product(buf, h, g, 1.0, G_q)
    elif not fixed:  # (the fixed-W solve forms J^T g itself, and no J^T A J)
        generalized_of(x.whole(buf, h, S_JNZ), h[I.H_JNZ], A, g, A_q, G_q)

    # 3. every other smooth force
    keep_start = keeps_step_start(m, d, buf, h)  # (before the control callback writes ctrl)
    control = x.i64(h[I.H_CONTROL])
    if control != 0:
        capi.call_generic(control, m, d)
    ctrl = x.f64s(x.i64(da + h[x.D_CTRL]), nu)
    bad = x.first_nonfinite(ctrl)
    if bad >= 0:
        x.fail(d, buf, h, nq + nv + bad)
        return
    actuator = actuator_forces(m, d, buf, h)
    if _bias_is_zero(ma, h):
        bias[:] = 0.0
    else:
        capi.call_rne(h[x.F_RNE], m, d, np.int32(0), capi.voidptr(bias.ctypes.data))
        if x.i64(ma + h[x.M_NTENDON]) != 0:  # qfrc_bias = mj_rne + mj_tendonBias (mj_fwdVelocity)
            capi.call_tendon_bias(h[x.F_TENDONBIAS], m, d, capi.voidptr(bias.ctypes.data))
    passive = x.f64s(x.i64(da + h[x.D_PASSIVE]), nv)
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
    if fixed:
        if not fixed_solve(m, d, buf, h, integrator, A, g, f, tau):
            x.fail(d, buf, h, not_pd_row(m, d, buf, h))
            return
    elif sphere_space:
        if not sphere_space_solve(m, d, buf, h, integrator, A, G_q, f, tau):
            x.fail(d, buf, h, not_pd_row(m, d, buf, h))
            return
    elif nefc == 0:
        symmetric = integrator_matrix(m, d, buf, h, M, integrator, qvel, True)
        piv = x.section(buf, h, x.S_PIV, nv)
        if not coupled_solve(M, A_q, f, G_q, qacc, tau, symmetric, piv):
            x.fail(d, buf, h, not_pd_row(m, d, buf, h))
            return
    else:
        W = x.block(buf, h, x.S_W, 0, nv, nv)
        symmetric = integrator_matrix(m, d, buf, h, W, integrator, qvel, True)
        status = constrained_solve(m, d, buf, h, W, symmetric, A_q, f, G_q, tau)
        if status >= 0:
            row = not_pd_row(m, d, buf, h) if status == x.G_NOT_PD else x.generic(h, status)
            x.fail(d, buf, h, row)
            return
    if x.first_nonfinite(tau) >= 0:
        x.fail(d, buf, h, x.generic(h, x.G_NONFINITE))
        return
    fluid = x.f64s(x.i64(da + h[x.D_FLUID]), nv)
    for a in range(nv):
        passive[a] += tau[a]
        fluid[a] += tau[a]

    # snapshot of the inputs and the state this evaluation used (or of the step's start, kept)
    if keep_start:
        h[I.H_SNAP] = SNAP_STALE_START
        return
    x.copy(x.section(buf, h, x.S_SNAP_CTRL, nu), ctrl)
    x.copy(x.section(buf, h, x.S_SNAP_APPLIED, nv), applied)
    x.copy(x.section(buf, h, x.S_SNAP_XFRC, 6 * nbody), xfrc_applied)
    x.section(buf, h, x.S_SNAP_TIME, 1)[0] = x.f64(da + h[I.H_TIME])
    save_state(m, d, buf, h)
    h[I.H_SNAP] = SNAP_TAKEN


@cfunc(types.void(types.voidptr, types.voidptr, types.int32, types.int32), **x.JIT)
def compute(m, d, instance, capability):
    """mjpPlugin.compute: the fluid force, added to qfrc_passive and qfrc_fluid."""
    buf = x.buffer(d, instance)
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    h[I.H_NCALLS] += 1
    if h[I.H_STATUS] >= 0:
        x.fail(d, buf, h, h[I.H_STATUS])
        return
    _evaluate(m, d, buf)


@njit(**x.JIT)
def compiled_layout_key():
    """access.LAYOUT_KEY as it was when this module's compiled code was made."""
    return x.LAYOUT_KEY
