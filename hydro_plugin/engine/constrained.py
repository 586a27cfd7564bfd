"""The fluid force when constraints act: the constrained accelerations under M + A_q.

MuJoCo's constraint solver finds the accelerations a that minimise

    1/2 (a - a0)' M (a - a0) + s(J a - aref),   M a0 = qfrc_smooth,

with s its convex constraint cost (equality constraints, joint and tendon limits, contacts,
friction loss; efc_* in mjData, docs "Computation"). Under the fluid its inertia must be
M' = M + A_q, with a0' solving M' a0' = f + G_q. The plugin therefore solves that problem itself,
with MuJoCo's own constraint rows, impedances (efc_D, efc_R) and references (efc_aref), by
Newton's method with an exact line search (s is piecewise quadratic), and returns the passive
force tau that makes MuJoCo's problem have the same minimiser:

    a' = argmin 1/2 (a - a0')' M' (a - a0') + s(J a - aref),
    q* = (M' + K)^-1 M' a'        (what the integrator should integrate, W = M + K),
    a_t = M^-1 W q*,              tau = W q* - f + J' ds/djar (J a_t - aref).

MuJoCo's solver, given qfrc_smooth = f + tau, then finds a_t (its optimality condition holds
there, and its problem is strictly convex), and its integrator solves W q'' = M a_t = W q*: the
step integrates q*. So (M + A_q) a' = f + G_q + J^T lambda holds inside one mj_step, with
MuJoCo's constraint model. For RK4 (K = 0) q* = a_t = a' and tau = G_q - A_q a'. With no
constraint rows this is the plain coupled solve.

Supported: everything with a piecewise-quadratic cost (equality, friction loss, limits,
frictionless and pyramidal contacts). Elliptic cones and the noslip post-processing are refused.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel import cholesky_solve, lu_solve

#: Newton steps before the constrained solve gives up (MuJoCo's own default is 100).
MAX_NEWTON = 100
#: Stop when the gradient is below this fraction of the force scale.
GRADIENT_TOLERANCE = 1e-13


@njit(**x.JIT)
def _row_dot(sparse, J, rownnz, rowadr, colind, nv, i, v):
    acc = 0.0
    if sparse:
        start = x.i32(rowadr + 4 * i)
        for k in range(x.i32(rownnz + 4 * i)):
            acc += x.f64(J + 8 * (start + k)) * v[x.i32(colind + 4 * (start + k))]
    else:
        for j in range(nv):
            acc += x.f64(J + 8 * (i * nv + j)) * v[j]
    return acc


@njit(**x.JIT)
def _row_add(sparse, J, rownnz, rowadr, colind, nv, i, scale, out, H):
    """out += scale J_i, and if H has rows, H += scale J_i^T J_i."""
    if sparse:
        start = x.i32(rowadr + 4 * i)
        count = x.i32(rownnz + 4 * i)
        for k in range(count):
            a = x.i32(colind + 4 * (start + k))
            ja = x.f64(J + 8 * (start + k))
            if out.shape[0]:
                out[a] += scale * ja
            if H.shape[0]:
                for k2 in range(count):
                    jb = x.f64(J + 8 * (start + k2))
                    H[a, x.i32(colind + 4 * (start + k2))] += scale * ja * jb
    else:
        for a in range(nv):
            ja = x.f64(J + 8 * (i * nv + a))
            if ja == 0.0:
                continue
            if out.shape[0]:
                out[a] += scale * ja
            if H.shape[0]:
                for b in range(nv):
                    H[a, b] += scale * ja * x.f64(J + 8 * (i * nv + b))


SATISFIED, QUADRATIC, LINEARNEG, LINEARPOS = 0, 1, 2, 3


@njit(**x.JIT)
def _force(i, ne, nf, jar, D, R, floss):
    """(efc force, state) of row i at jar, as mj_constraintUpdate has them: -D jar where the
    cost is quadratic, -+floss on friction's linear zones, 0 where an inequality is satisfied."""
    if i < ne:
        return -D * jar, QUADRATIC
    if i < ne + nf:
        if jar <= -R * floss:
            return floss, LINEARNEG
        if jar >= R * floss:
            return -floss, LINEARPOS
        return -D * jar, QUADRATIC
    if jar >= 0.0:
        return 0.0, SATISFIED
    return -D * jar, QUADRATIC


@njit(**x.JIT)
def constrained_solve(m, d, buf, h, W, symmetric, A_q, f, G_q, tau):
    """tau <- the fluid force of the module docstring. Returns -1, or the generic message
    index of the failure (elliptic cone, noslip, not positive definite, not converged)."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    nv = h[I.H_NV]
    ne, nf, nefc = x.i32(da + h[I.H_NE]), x.i32(da + h[I.H_NF]), x.i32(da + h[I.H_NEFC])
    if x.i32(ma + h[x.M_NOSLIP]) > 0:
        return x.G_NOSLIP
    efc_type = carray(capi.voidptr(x.i64(da + h[x.D_EFC_TYPE])), nefc, np.int32)
    for i in range(nefc):
        if efc_type[i] == x.CONTACT_ELLIPTIC:
            return x.G_ELLIPTIC
    capi.call_generic(h[x.F_REFCON], m, d)  # efc_aref: MuJoCo computes it after this stage
    sparse = capi.call_int_of(h[x.F_ISSPARSE], m) != 0
    J = x.i64(da + h[x.D_EFC_J])
    rownnz, rowadr = x.i64(da + h[x.D_EFC_ROWNNZ]), x.i64(da + h[x.D_EFC_ROWADR])
    colind = x.i64(da + h[x.D_EFC_COLIND])
    D = x.f64s(x.i64(da + h[x.D_EFC_D]), nefc)
    R = x.f64s(x.i64(da + h[x.D_EFC_R]), nefc)
    floss = x.f64s(x.i64(da + h[x.D_EFC_FLOSS]), nefc)
    aref = x.f64s(x.i64(da + h[x.D_EFC_AREF]), nefc)

    Mp = x.block(buf, h, x.S_MP, 0, nv, nv)
    H = x.block(buf, h, x.S_H, 0, nv, nv)
    a = x.section(buf, h, x.S_ACC, nv)
    grad = x.section(buf, h, x.S_GRAD, nv)
    delta = x.section(buf, h, x.S_DELTA, nv)
    rhs = x.section(buf, h, x.S_RHS, nv)
    work = x.section(buf, h, x.S_WORK, nv)
    none = x.section(buf, h, x.S_WORK, 0)
    flat = x.block(buf, h, x.S_WORK, 0, 0, 0)

    capi.call_full_m(h[x.F_FULLM], m, d, capi.voidptr(Mp.ctypes.data))
    for r in range(nv):
        rhs[r] = f[r] + G_q[r]
        for c in range(nv):
            Mp[r, c] += A_q[r, c]
    H[:, :] = Mp
    a[:] = rhs
    if not cholesky_solve(H, a):
        return x.G_NOT_PD

    capi.call_one(h[x.F_MARK], d)
    size = np.uintp(max(nefc, 1))
    jar = carray(capi.call_alloc(h[x.F_ALLOC], d, size), max(nefc, 1), np.float64)
    jd = carray(capi.call_alloc(h[x.F_ALLOC], d, size), max(nefc, 1), np.float64)
    status = x.G_NOT_CONVERGED
    for _ in range(MAX_NEWTON):
        # gradient M' a - rhs - J^T force, Hessian M' + sum over quadratic rows of D J^T J
        scale = 0.0
        for r in range(nv):
            acc = 0.0
            for c in range(nv):
                acc += Mp[r, c] * a[c]
            work[r] = acc - rhs[r]
            scale = max(scale, abs(acc), abs(rhs[r]))
        grad[:] = work
        H[:, :] = Mp
        for i in range(nefc):
            jar[i] = _row_dot(sparse, J, rownnz, rowadr, colind, nv, i, a) - aref[i]
            force, state = _force(i, ne, nf, jar[i], D[i], R[i], floss[i])
            scale = max(scale, abs(force))
            _row_add(sparse, J, rownnz, rowadr, colind, nv, i, -force, grad, flat)
            if state == QUADRATIC:
                _row_add(sparse, J, rownnz, rowadr, colind, nv, i, D[i], none, H)
        worst = 0.0
        for r in range(nv):
            worst = max(worst, abs(grad[r]))
        if worst <= GRADIENT_TOLERANCE * max(scale, 1e-300):
            status = -1
            break
        for r in range(nv):
            delta[r] = -grad[r]
        if not cholesky_solve(H, delta):
            status = x.G_NOT_PD
            break
        alpha, same = _line_search(Mp, work, delta, jar, jd, sparse, J, rownnz, rowadr, colind,
                                   nv, nefc, ne, nf, D, R, floss)  # fmt: skip
        moved = 0.0
        for r in range(nv):
            a[r] += alpha * delta[r]
            moved = max(moved, abs(alpha * delta[r]) - 1e-15 * abs(a[r]))
        # a full Newton step that kept every row's state ends on the exact minimiser of a
        # piecewise-quadratic cost; a step below round-off cannot improve it
        if (same and alpha == 1.0) or moved <= 0.0:
            status = -1
            break
    capi.call_one(h[x.F_FREESTACK], d)
    if status >= 0:
        return status
    return _fluid_force(m, d, buf, h, W, symmetric, A_q, f, Mp, a, tau, sparse, J, rownnz,
                        rowadr, colind, nefc, ne, nf, D, R, floss, aref)  # fmt: skip


@njit(**x.JIT)
def _line_search(Mp, g0, delta, jar, jd, sparse, J, rownnz, rowadr, colind, nv, nefc, ne, nf, D,
                 R, floss):  # fmt: skip
    """(alpha, same): the exact minimiser alpha of phi(alpha) = cost(a + alpha delta), and
    whether every row has the same state there as at alpha = 0. phi' is piecewise linear and
    increasing: phi'(alpha) = delta.g0 + alpha delta.M'delta - sum jd force(alpha), g0 = M'a -
    rhs. Newton on phi', kept inside a bracket, ends on the segment's root."""
    b0, c1 = 0.0, 0.0
    for r in range(nv):
        acc = 0.0
        for c in range(nv):
            acc += Mp[r, c] * delta[c]
        b0 += delta[r] * g0[r]
        c1 += delta[r] * acc
    for i in range(nefc):
        jd[i] = _row_dot(sparse, J, rownnz, rowadr, colind, nv, i, delta)
    lo, hi, alpha = 0.0, np.inf, 1.0
    for _ in range(60):
        slope, curve, same = b0 + alpha * c1, c1, True
        for i in range(nefc):
            force, state = _force(i, ne, nf, jar[i] + alpha * jd[i], D[i], R[i], floss[i])
            slope -= jd[i] * force
            if state == QUADRATIC:
                curve += D[i] * jd[i] * jd[i]
            if state != _force(i, ne, nf, jar[i], D[i], R[i], floss[i])[1]:
                same = False
        if same or abs(slope) <= 1e-15 * max(abs(b0), 1e-300):
            break  # on the starting piece phi' is linear, and alpha = 1 is its root
        if slope < 0.0:
            lo = alpha
        else:
            hi = alpha
        step = alpha - slope / curve
        if lo < step < hi:
            alpha = step
        elif hi < np.inf:
            alpha = 0.5 * (lo + hi)
        else:
            alpha = 2.0 * alpha
    return alpha, same


@njit(**x.JIT)
def _fluid_force(m, d, buf, h, W, symmetric, A_q, f, Mp, a, tau, sparse, J, rownnz, rowadr,
                 colind, nefc, ne, nf, D, R, floss, aref):  # fmt: skip
    """tau = W q* - f - J^T force(J a_t - aref) with q* = (M' + K)^-1 M' a', a_t = M^-1 W q*."""
    nv = h[I.H_NV]
    H = x.block(buf, h, x.S_H, 0, nv, nv)
    q = x.section(buf, h, x.S_QACC, nv)
    y = x.section(buf, h, x.S_RHS, nv)
    piv = x.section(buf, h, x.S_PIV, nv)
    a_t = x.section(buf, h, x.S_GRAD, nv)
    none = x.block(buf, h, x.S_WORK, 0, 0, 0)
    if x.i32(capi.address_of(m) + h[x.M_INTEGRATOR]) == x.RK4:
        q[:] = a  # K = 0
    else:
        # q* solves (W + A_q) q* = M' a', and W + A_q = M' + K
        for r in range(nv):
            acc = 0.0
            for c in range(nv):
                acc += Mp[r, c] * a[c]
            q[r] = acc
        for r in range(nv):
            for c in range(nv):
                H[r, c] = W[r, c] + A_q[r, c]
        solved = cholesky_solve(H, q) if symmetric else lu_solve(H, q, piv)
        if not solved:
            return x.G_NOT_PD
    for r in range(nv):
        acc = 0.0
        for c in range(nv):
            acc += W[r, c] * q[c]
        y[r] = acc
    capi.call_solve_m(
        h[x.F_SOLVEM], m, d, capi.voidptr(a_t.ctypes.data), capi.voidptr(y.ctypes.data),
        np.int32(1),
    )  # fmt: skip
    for r in range(nv):
        tau[r] = y[r] - f[r]
    # MuJoCo's solver starts from its warm start and stops at its tolerance (1e-8 by default):
    # starting it at the minimiser makes its answer exact
    warm = x.f64s(x.i64(capi.address_of(d) + h[x.D_WARMSTART]), nv)
    warm[:] = a_t
    for i in range(nefc):
        jar = _row_dot(sparse, J, rownnz, rowadr, colind, nv, i, a_t) - aref[i]
        force, _ = _force(i, ne, nf, jar, D[i], R[i], floss[i])
        _row_add(sparse, J, rownnz, rowadr, colind, nv, i, -force, tau, none)
    return -1
