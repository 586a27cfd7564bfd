"""The coupled solve in sphere space, for models with many dofs (issue 12).

The dense solve (W + J^T A J) q'' = r (r = f + G_q, W the integrator's matrix) costs nv^3/3
and forming J^T A J about nv^2 3n. Here the fluid's force tau = G_q - J^T A J q'' needs only the
centres' part y = A J q'' (Woodbury's identity): with u = J W^-1 r and S = J W^-1 J^T (3n x 3n),

    J q'' = u - S y,   y = A J q''   =>   (I + A S) y = A u,   tau = G_q - J^T y.

The structures of :mod:`hydro_plugin.engine.trees` make every piece cheap: J has a sphere's
chain of nonzeros per row (:func:`sparse_jacobian`), W and S are block diagonal over the
kinematic trees, and each tree's W block is a small dense matrix (Cholesky, or LU for the
implicit integrators). The 3n sphere system is solved by :mod:`hydro_plugin.engine.sphere_system`.
tests/test_sphere_space.py compares it with the dense solve.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine import trees as T
from hydro_plugin.engine.integrator import (
    euler_damping,
    implicit_derivatives,
    live_qvel,
    tree_matrix,
)
from hydro_plugin.engine.sphere_system import (
    INERTIA_FORM_MAX,
    V_B,
    dense_product,
    int_section,
    solve_inertia_form,
    solve_system,
    tree_table,
    vector,
)
from hydro_plugin.kernel import (
    cholesky_factor,
    cholesky_forward,
    lu_backsolve,
    lu_factor,
)


@njit(**x.JIT)
def _chains(buf, h):
    """The chain table (n + 1 offsets, then the dofs), the dofs alone, and the J values along
    the chains (three rows of the chain's length per sphere) of the instance."""
    n = h[I.H_N]
    chain = int_section(buf, h, x.S_CHAIN, n + 1)
    chain = int_section(buf, h, x.S_CHAIN, n + 1 + chain[n])
    return chain, chain[n + 1 :], x.whole(buf, h, x.S_JVAL)


@njit(**x.JIT)
def sparse_jacobian(m, d, buf, h, rotating):
    """The nonzeros of the centre Jacobian J along each sphere's chain (jval: three rows of the
    chain's length per sphere), V = J q' and, on rotating chains, c = J' q'. A constant J
    (H_CONSTJ) is computed once per mjData."""
    da = capi.address_of(d)
    n, nv = h[I.H_N], h[I.H_NV]
    chain, dofs, jval = _chains(buf, h)
    rows = x.block(buf, h, x.S_JDOT, 0, 3, nv)
    geoms = int_section(buf, h, x.S_GEOMS, n)
    bodies = int_section(buf, h, x.S_BODIES, n)
    qvel = x.f64s(x.i64(da + h[x.D_QVEL]), nv)
    V = x.section(buf, h, x.S_V, 3 * n)
    c = x.section(buf, h, x.S_C, 3 * n)
    geom_xpos = x.i64(da + h[x.D_GEOM_XPOS])
    fresh = h[I.H_JSREADY] == 0 or h[I.H_CONSTJ] == 0
    if not fresh:  # a kept J: have its slide axes moved (access.axes_keep)?
        fresh = x.axes_moved(d, buf, h)
    for s in range(n):
        start, length = chain[s], chain[s + 1] - chain[s]
        centre = capi.voidptr(geom_xpos + 24 * geoms[s])
        if fresh and length > 0:
            capi.call_jac(
                h[x.F_JAC], m, d, capi.voidptr(rows.ctypes.data), capi.voidptr(0), centre,
                np.int32(bodies[s]),
            )  # fmt: skip
            for k in range(3):
                for t in range(length):
                    jval[3 * start + k * length + t] = rows[k, dofs[start + t]]
        for k in range(3):
            acc = 0.0
            for t in range(length):
                acc += jval[3 * start + k * length + t] * qvel[dofs[start + t]]
            V[3 * s + k] = acc
        if rotating:
            if length > 0:
                capi.call_jac(
                    h[x.F_JACDOT], m, d, capi.voidptr(rows.ctypes.data), capi.voidptr(0),
                    centre, np.int32(bodies[s]),
                )  # fmt: skip
            for k in range(3):
                acc = 0.0
                for t in range(length):
                    acc += rows[k, dofs[start + t]] * qvel[dofs[start + t]]
                c[3 * s + k] = acc
    if fresh and h[I.H_CONSTJ] != 0:
        x.axes_forget(buf, h)
        for t in range(chain[n]):
            x.axes_keep(m, d, buf, h, dofs[t])
    h[I.H_JSREADY] = 1


@njit(**x.JIT)
def sparse_transpose_product(buf, h, w, scale, out):
    """out (nv,) += scale J^T w (w: 3n centre forces)."""
    n = h[I.H_N]
    chain, dofs, jval = _chains(buf, h)
    for s in range(n):
        start, length = chain[s], chain[s + 1] - chain[s]
        for k in range(3):
            ws = scale * w[3 * s + k]
            for t in range(length):
                out[dofs[start + t]] += jval[3 * start + k * length + t] * ws


@njit(**x.JIT)
def _tree_blocks(m, d, buf, h, integrator, r, u):
    """Per fluid tree: W's block factorized, u = J W^-1 r on its spheres and
    S = J W^-1 J^T (the rows of X = W^-1 J^T first, or of L^-1 J^T for W = L L^T)."""
    nv = h[I.H_NV]
    chain, dofs, jval = _chains(buf, h)
    table, nt, spheres = tree_table(buf, h)
    sblk = x.whole(buf, h, x.S_SBLK)
    damped = False
    if integrator == x.EULER:
        damped = euler_damping(m, live_qvel(d, h), buf, h, x.section(buf, h, x.S_DAMP, nv))
    implicit_derivatives(m, d, h, integrator)
    xr = x.section(buf, h, x.S_ACC, nv)
    u[:] = 0.0
    for t in range(nt):
        rec = table[1 + T.TREE_WORDS * t : 1 + T.TREE_WORDS * (t + 1)]
        a0, k, first, ns = rec[T.T_DOF], rec[T.T_NDOF], rec[T.T_SPH], rec[T.T_NSPH]
        m3 = 3 * ns
        W = x.block(buf, h, x.S_WBLK, rec[T.T_W], k, k)
        piv = x.words(buf, h, x.S_WPIV, rec[T.T_WPIV], k)
        X = x.block(buf, h, x.S_XBLK, rec[T.T_X], m3, k)
        symmetric = tree_matrix(m, d, buf, h, W, integrator, a0, k, rec[T.T_JNT], rec[T.T_NJNT],
                                damped)  # fmt: skip
        if not (cholesky_factor(W) if symmetric else lu_factor(W, piv)):
            return False
        xt = xr[a0 : a0 + k]
        for i in range(k):
            xt[i] = r[a0 + i]
        # X's rows: J_row^T solved with W; u = J W^-1 r. With W = L L^T (Cholesky) only the
        # forward half is needed: X = L^-1 J^T, xt = L^-1 r, u = X xt and S = X X^T.
        if symmetric:
            cholesky_forward(W, xt)
        else:
            lu_backsolve(W, piv, xt)
        for q in range(ns):
            s = spheres[first + q]
            start, length = chain[s], chain[s + 1] - chain[s]
            for kk in range(3):
                col = X[3 * q + kk]
                for i in range(k):
                    col[i] = 0.0
                if symmetric:
                    for e in range(length):
                        col[dofs[start + e] - a0] = jval[3 * start + kk * length + e]
                    cholesky_forward(W, col)
                    acc = 0.0
                    for i in range(k):
                        acc += col[i] * xt[i]
                else:
                    acc = 0.0
                    for e in range(length):
                        value = jval[3 * start + kk * length + e]
                        col[dofs[start + e] - a0] = value
                        acc += value * xt[dofs[start + e] - a0]
                    lu_backsolve(W, piv, col)
                u[3 * s + kk] = acc
        off = rec[T.T_S]
        for q in range(ns):  # S[row, col] = J_row . W^-1 J_col^T
            s = spheres[first + q]
            start, length = chain[s], chain[s + 1] - chain[s]
            for kk in range(3):
                row = off + (3 * q + kk) * m3
                if symmetric:
                    own = X[3 * q + kk]
                    for c in range(m3):
                        acc = 0.0
                        for i in range(k):
                            acc += own[i] * X[c, i]
                        sblk[row + c] = acc
                    continue
                for c in range(m3):
                    acc = 0.0
                    for e in range(length):
                        dof = dofs[start + e] - a0
                        acc += jval[3 * start + kk * length + e] * X[c, dof]
                    sblk[row + c] = acc
    return True


@njit(**x.JIT)
def sphere_space_solve(m, d, buf, h, integrator, A, G_q, f, tau):
    """tau <- G_q - J^T y (module docstring). Returns False when a tree's W block or the
    sphere system is singular (or, for Cholesky, not positive definite)."""
    n, nv = h[I.H_N], h[I.H_NV]
    m3 = 3 * n
    rhs = x.section(buf, h, x.S_RHS, nv)
    u = x.section(buf, h, x.S_U, m3)
    y = x.section(buf, h, x.S_Y, m3)
    b = vector(buf, h, V_B)
    for a in range(nv):
        rhs[a] = f[a] + G_q[a]
    if not _tree_blocks(m, d, buf, h, integrator, rhs, u):
        return False
    dense_product(A, u, b)
    # S is symmetric where W is (Euler, RK4; not the implicit integrators, whose free-body
    # blocks carry MuJoCo's non-symmetric gyroscopic derivative)
    symmetric = integrator == x.EULER or integrator == x.RK4
    if not (symmetric and m3 <= INERTIA_FORM_MAX and solve_inertia_form(buf, h, A, u, b, y)):
        if not solve_system(buf, h, A, b, y):
            return False
    tau[:] = G_q
    sparse_transpose_product(buf, h, y, -1.0, tau)
    return True
