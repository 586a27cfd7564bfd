"""The coupled solve in sphere space, for models with many dofs (issue 12).

The dense solve (W + J^T A J) q'' = r (r = f + G_q, W the integrator's matrix) costs nv^3/3
and forming J^T A J about nv^2 3n. Here the fluid's force tau = G_q - J^T A J q'' needs only the
centres' part y = A J q'' (Woodbury's identity): with u = J W^-1 r and S = J W^-1 J^T (3n x 3n),

    J q'' = u - S y,   y = A J q''   =>   (I + A S) y = A u,   tau = G_q - J^T y.

The structures of :mod:`hydro_plugin.engine.trees` make every piece cheap: J has a sphere's
chain of nonzeros per row (:func:`sparse_jacobian`), W and S are block diagonal over the
kinematic trees, and each tree's W block is a small dense matrix (Cholesky, or LU for the
implicit integrators). A here is the plugin's share (the ballast removed), so A S is small: the
sphere system is solved by GMRES with the trees' own blocks of I + A S as right preconditioner,
to a residual below ``TOLERANCE`` of the right-hand side (checked on the true residual), and by
LU where that fails or the system is small. Each Krylov step costs one product with the dense A,
instead of the O((3n)^3) factorization. tests/test_sphere_space.py compares it with the dense
solve.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine import trees as T
from hydro_plugin.engine.integrator import euler_damping, implicit_derivatives, tree_matrix
from hydro_plugin.kernel import (
    cholesky_factor,
    cholesky_forward,
    lu_backsolve,
    lu_factor,
    lu_solve,
)

#: Krylov steps per GMRES cycle (the instance buffer's size), and cycles before the LU fallback.
KRYLOV = I.KRYLOV
CYCLES = 3
#: The sphere system is solved to a true residual below this fraction of its right-hand side.
TOLERANCE = 1e-14
#: Sphere systems up to this size (3n) are solved by LU of I + A S formed explicitly: faster
#: than preconditioned GMRES up to about eight spheres (scripts/bench_scale.py's profile).
DIRECT_MAX = 24


@njit(**x.JIT)
def _ints(buf, h, name_index, n):
    return carray(capi.voidptr(buf + 8 * h[name_index]), n, np.int64)


@njit(**x.JIT)
def _chains(buf, h):
    """The chain table (n + 1 offsets, then the dofs), the dofs alone, and the J values along
    the chains (three rows of the chain's length per sphere) of the instance."""
    n = h[I.H_N]
    chain = _ints(buf, h, x.S_CHAIN, n + 1)
    chain = _ints(buf, h, x.S_CHAIN, n + 1 + chain[n])
    return chain, chain[n + 1 :], x.whole(buf, h, x.S_JVAL)


@njit(**x.JIT)
def _trees(buf, h):
    """The tree table (the count, then TREE_WORDS per tree), the count, and the sphere list."""
    nt = _ints(buf, h, x.S_TINFO, 1)[0]
    table = _ints(buf, h, x.S_TINFO, 1 + T.TREE_WORDS * nt + h[I.H_N])
    return table, nt, table[1 + T.TREE_WORDS * nt :]


@njit(**x.JIT)
def sparse_jacobian(m, d, buf, h, rotating):
    """The nonzeros of the centre Jacobian J along each sphere's chain (jval: three rows of the
    chain's length per sphere), V = J q' and, on rotating chains, c = J' q'. A constant J
    (H_CONSTJ) is computed once per mjData."""
    da = capi.address_of(d)
    n, nv = h[I.H_N], h[I.H_NV]
    chain, dofs, jval = _chains(buf, h)
    rows = x.block(buf, h, x.S_JDOT, 0, 3, nv)
    geoms = _ints(buf, h, x.S_GEOMS, n)
    bodies = _ints(buf, h, x.S_BODIES, n)
    qvel = x.f64s(x.i64(da + h[x.D_QVEL]), nv)
    V = x.section(buf, h, x.S_V, 3 * n)
    c = x.section(buf, h, x.S_C, 3 * n)
    geom_xpos = x.i64(da + h[x.D_GEOM_XPOS])
    fresh = h[I.H_JSREADY] == 0 or h[I.H_CONSTJ] == 0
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


#: 3n-vectors of the svec section: GMRES's residual, preconditioned vector, new direction and
#: product scratch, the right-hand side, and the trees' gathered local vector.
V_R, V_Z, V_W, V_WORK, V_B, V_LOCAL = range(6)
NVEC = 6


@njit(**x.JIT)
def _vec(buf, h, slot):
    m3 = 3 * h[I.H_N]
    return x.section(buf, h, x.S_SVEC, (slot + 1) * m3)[slot * m3 :]


@njit(**x.JIT)
def _tree_blocks(m, d, buf, h, integrator, r, u):
    """Per fluid tree: W's block factorized, u = J W^-1 r on its spheres and
    S = J W^-1 J^T (the rows of X = W^-1 J^T first, or of L^-1 J^T for W = L L^T)."""
    nv = h[I.H_NV]
    chain, dofs, jval = _chains(buf, h)
    table, nt, spheres = _trees(buf, h)
    sblk = x.whole(buf, h, x.S_SBLK)
    damped = False
    if integrator == x.EULER:
        damped = euler_damping(m, buf, h, x.section(buf, h, x.S_DAMP, nv))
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
def _tree_apply(buf, h, blocks, p, out, identity):
    """out <- Bd p with Bd block diagonal over the fluid trees, its blocks in `blocks` (the S or
    the preconditioner section; both at the S offsets), zero or (identity) the identity on
    spheres fixed to the world."""
    table, nt, spheres = _trees(buf, h)
    if identity:
        out[:] = p
    else:
        out[:] = 0.0
    local = _vec(buf, h, V_LOCAL)
    for t in range(nt):
        base = 1 + T.TREE_WORDS * t
        first, ns, off = table[base + T.T_SPH], table[base + T.T_NSPH], table[base + T.T_S]
        m3 = 3 * ns
        for q in range(ns):
            s = spheres[first + q]
            local[3 * q] = p[3 * s]
            local[3 * q + 1] = p[3 * s + 1]
            local[3 * q + 2] = p[3 * s + 2]
        for q in range(ns):
            s = spheres[first + q]
            for kk in range(3):
                row = off + (3 * q + kk) * m3
                acc = 0.0
                for c in range(m3):
                    acc += blocks[row + c] * local[c]
                out[3 * s + kk] = acc


@njit(**x.JIT)
def _preconditioner(buf, h, A):
    """Each tree's block of (I + A S)^-1, (I + A_tt S_t)^-1 with A_tt A between the tree's
    spheres, explicitly (LU in the B section's scratch)."""
    table, nt, spheres = _trees(buf, h)
    sblk = x.whole(buf, h, x.S_SBLK)
    pblk = x.whole(buf, h, x.S_PBLK)
    e = _vec(buf, h, V_R)
    for t in range(nt):
        base = 1 + T.TREE_WORDS * t
        first, ns, off = table[base + T.T_SPH], table[base + T.T_NSPH], table[base + T.T_S]
        m3 = 3 * ns
        P = x.block(buf, h, x.S_B, 0, m3, m3)
        piv = x.words(buf, h, x.S_PPIV, table[base + T.T_PPIV], m3)
        for r in range(m3):
            ar = 3 * spheres[first + r // 3] + r % 3
            for c in range(m3):
                acc = 1.0 if r == c else 0.0
                for j in range(m3):
                    acc += A[ar, 3 * spheres[first + j // 3] + j % 3] * sblk[off + j * m3 + c]
                P[r, c] = acc
        if not lu_factor(P, piv):
            return False
        for c in range(m3):
            col = e[:m3]
            col[:] = 0.0
            col[c] = 1.0
            lu_backsolve(P, piv, col)
            for r in range(m3):
                pblk[off + r * m3 + c] = col[r]
    return True


#: Reassociation lets the compiler vectorize the dot products of the Krylov steps (their sums
#: change at round-off level only).
_VECTORIZED = {**x.JIT, "fastmath": {"reassoc", "contract"}}


@njit(**_VECTORIZED)
def _product(A, v, out):
    """out <- A v (3n x 3n dense, row by row)."""
    m3 = v.shape[0]
    for r in range(m3):
        row = A[r]
        acc = 0.0
        for s in range(m3):
            acc += row[s] * v[s]
        out[r] = acc


@njit(**_VECTORIZED)
def _dot(a, b):
    acc = 0.0
    for k in range(a.shape[0]):
        acc += a[k] * b[k]
    return acc


@njit(**x.JIT)
def _system_product(buf, h, A, p, out, work):
    """out <- (I + A S) p."""
    _tree_apply(buf, h, x.whole(buf, h, x.S_SBLK), p, work, False)
    _product(A, work, out)
    for r in range(p.shape[0]):
        out[r] += p[r]


@njit(**x.JIT)
def _norm(v):
    return math.sqrt(_dot(v, v))


@njit(**x.JIT)
def _gmres(buf, h, A, b, y):
    """y <- (I + A S)^-1 b by right-preconditioned GMRES (module docstring); False when the
    true residual stays above TOLERANCE |b|."""
    m3 = b.shape[0]
    r, z, w, work = _vec(buf, h, V_R), _vec(buf, h, V_Z), _vec(buf, h, V_W), _vec(buf, h, V_WORK)
    basis = x.block(buf, h, x.S_KRYLOV, 0, KRYLOV + 1, m3)
    H = x.block(buf, h, x.S_HESS, 0, KRYLOV + 1, KRYLOV)
    rot = x.section(buf, h, x.S_GIVENS, 3 * KRYLOV + 1)
    cs, sn, gv = rot[:KRYLOV], rot[KRYLOV : 2 * KRYLOV], rot[2 * KRYLOV :]
    bnorm = _norm(b)
    _tree_apply(buf, h, x.whole(buf, h, x.S_PBLK), b, y, True)
    if bnorm == 0.0:
        return True
    for _cycle in range(CYCLES):
        _system_product(buf, h, A, y, r, work)
        for k in range(m3):
            r[k] = b[k] - r[k]
        beta = _norm(r)
        if beta <= TOLERANCE * bnorm:
            return True
        for k in range(m3):
            basis[0, k] = r[k] / beta
        gv[:] = 0.0
        gv[0] = beta
        steps = 0
        for j in range(KRYLOV):
            _tree_apply(buf, h, x.whole(buf, h, x.S_PBLK), basis[j], z, True)
            _system_product(buf, h, A, z, w, work)
            for i in range(j + 1):  # modified Gram-Schmidt
                hij = _dot(w, basis[i])
                H[i, j] = hij
                for k in range(m3):
                    w[k] -= hij * basis[i, k]
            hn = _norm(w)
            H[j + 1, j] = hn
            for i in range(j):  # previous rotations on the new column
                a, c = H[i, j], H[i + 1, j]
                H[i, j] = cs[i] * a + sn[i] * c
                H[i + 1, j] = -sn[i] * a + cs[i] * c
            a, c = H[j, j], H[j + 1, j]
            rad = math.sqrt(a * a + c * c)
            cs[j], sn[j] = (1.0, 0.0) if rad == 0.0 else (a / rad, c / rad)
            H[j, j] = rad
            H[j + 1, j] = 0.0
            gv[j + 1] = -sn[j] * gv[j]
            gv[j] = cs[j] * gv[j]
            steps = j + 1
            if abs(gv[j + 1]) <= 0.1 * TOLERANCE * bnorm or hn == 0.0:
                break
            for k in range(m3):
                basis[j + 1, k] = w[k] / hn
        for i in range(steps - 1, -1, -1):  # back substitution, coefficients into gv
            acc = gv[i]
            for k in range(i + 1, steps):
                acc -= H[i, k] * gv[k]
            gv[i] = acc / H[i, i] if H[i, i] != 0.0 else 0.0
        for k in range(m3):
            acc = 0.0
            for i in range(steps):
                acc += gv[i] * basis[i, k]
            w[k] = acc
        _tree_apply(buf, h, x.whole(buf, h, x.S_PBLK), w, z, True)
        for k in range(m3):
            y[k] += z[k]
    _system_product(buf, h, A, y, r, work)
    for k in range(m3):
        r[k] = b[k] - r[k]
    return _norm(r) <= TOLERANCE * bnorm


@njit(**x.JIT)
def _system_matrix(buf, h, A, B):
    """B <- I + A S (3n x 3n). S is block diagonal over the trees (zero on spheres fixed to the
    world), so a tree's columns of A S are A's columns of the tree's spheres times its S block:
    3n (3 n_t)^2 products per tree instead of a dense (3n)^3 product."""
    table, nt, spheres = _trees(buf, h)
    sblk = x.whole(buf, h, x.S_SBLK)
    m3 = B.shape[0]
    B[:, :] = 0.0
    for t in range(nt):
        base = 1 + T.TREE_WORDS * t
        first, ns, off = table[base + T.T_SPH], table[base + T.T_NSPH], table[base + T.T_S]
        mt = 3 * ns
        for r in range(m3):
            for p in range(ns):  # B[r, sphere p's three columns] = sum_q A[r, q's] S_qp
                c0 = 3 * spheres[first + p]
                acc0, acc1, acc2 = 0.0, 0.0, 0.0
                for q in range(ns):
                    a = 3 * spheres[first + q]
                    w0, w1, w2 = A[r, a], A[r, a + 1], A[r, a + 2]
                    s = off + 3 * q * mt + 3 * p
                    acc0 += w0 * sblk[s] + w1 * sblk[s + mt] + w2 * sblk[s + 2 * mt]
                    acc1 += w0 * sblk[s + 1] + w1 * sblk[s + mt + 1] + w2 * sblk[s + 2 * mt + 1]
                    acc2 += w0 * sblk[s + 2] + w1 * sblk[s + mt + 2] + w2 * sblk[s + 2 * mt + 2]
                B[r, c0], B[r, c0 + 1], B[r, c0 + 2] = acc0, acc1, acc2
    for r in range(m3):
        B[r, r] += 1.0


@njit(**x.JIT)
def _direct(buf, h, A, b, y):
    """y <- (I + A S)^-1 b by LU of the dense 3n x 3n matrix."""
    m3 = b.shape[0]
    B = x.block(buf, h, x.S_B, 0, m3, m3)
    _system_matrix(buf, h, A, B)
    y[:] = b
    return lu_solve(B, y, x.section(buf, h, x.S_PIVS, m3))


@njit(**x.JIT)
def sphere_space_solve(m, d, buf, h, integrator, A, G_q, f, tau):
    """tau <- G_q - J^T y (module docstring). Returns False when a tree's W block or the
    sphere system is singular (or, for Cholesky, not positive definite)."""
    n, nv = h[I.H_N], h[I.H_NV]
    m3 = 3 * n
    rhs = x.section(buf, h, x.S_RHS, nv)
    u = x.section(buf, h, x.S_U, m3)
    y = x.section(buf, h, x.S_Y, m3)
    b = _vec(buf, h, V_B)
    for a in range(nv):
        rhs[a] = f[a] + G_q[a]
    if not _tree_blocks(m, d, buf, h, integrator, rhs, u):
        return False
    _product(A, u, b)
    if m3 <= DIRECT_MAX:
        if not _direct(buf, h, A, b, y):
            return False
    else:
        if not _preconditioner(buf, h, A):
            return False
        if not _gmres(buf, h, A, b, y) and not _direct(buf, h, A, b, y):
            return False
    tau[:] = G_q
    sparse_transpose_product(buf, h, y, -1.0, tau)
    return True
