"""The sphere system of the sphere-space solve, (I + A S) y = b (3n x 3n; engine/sphere_space.py).

A here is the plugin's share of the fluid inertia (the ballast removed), so A S is small. S is
block diagonal over the kinematic trees (its blocks in the instance's S section). Small systems
(3n <= ``DIRECT_MAX``) are solved by LU of I + A S formed tree by tree, or, up to
``INERTIA_FORM_MAX`` and where S is symmetric and invertible, in the symmetric inertia form
(:func:`solve_inertia_form`); larger ones by GMRES with
the trees' own blocks of I + A S as right preconditioner, to a true residual below ``TOLERANCE``
of the right-hand side, and by that LU where GMRES fails. Each Krylov step costs one product
with the dense A instead of the O((3n)^3) factorization.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine import trees as T
from hydro_plugin.kernel import (
    cholesky_backsolve,
    cholesky_factor,
    cholesky_solve,
    lu_backsolve,
    lu_factor,
    lu_solve,
    spd3_inverse,
)

#: Krylov steps per GMRES cycle (the instance buffer's size), and cycles before the LU fallback.
KRYLOV = I.KRYLOV
CYCLES = 3
#: The sphere system is solved to a true residual below this fraction of its right-hand side.
TOLERANCE = 1e-14
#: Sphere systems up to this size (3n) are solved by LU of I + A S formed explicitly: faster
#: than preconditioned GMRES up to about eight spheres (scripts/bench_scale.py's profile).
DIRECT_MAX = 24
#: Sphere systems up to this size whose S is symmetric and invertible are solved in inertia form
#: (:func:`solve_inertia_form`): faster than GMRES up to about sixteen spheres.
INERTIA_FORM_MAX = 48


@njit(**x.JIT)
def int_section(buf, h, name_index, n):
    return carray(capi.voidptr(buf + 8 * h[name_index]), n, np.int64)


@njit(**x.JIT)
def tree_table(buf, h):
    """The tree table (the count, then TREE_WORDS per tree), the count, and the sphere list."""
    nt = int_section(buf, h, x.S_TINFO, 1)[0]
    table = int_section(buf, h, x.S_TINFO, 1 + T.TREE_WORDS * nt + h[I.H_N])
    return table, nt, table[1 + T.TREE_WORDS * nt :]


#: 3n-vectors of the svec section: GMRES's residual, preconditioned vector, new direction and
#: product scratch, the right-hand side, and the trees' gathered local vector.
V_R, V_Z, V_W, V_WORK, V_B, V_LOCAL = range(6)
NVEC = 6


@njit(**x.JIT)
def vector(buf, h, slot):
    m3 = 3 * h[I.H_N]
    return x.section(buf, h, x.S_SVEC, (slot + 1) * m3)[slot * m3 :]


@njit(**x.JIT)
def _tree_apply(buf, h, blocks, p, out, identity):
    """out <- Bd p with Bd block diagonal over the fluid trees, its blocks in `blocks` (the S or
    the preconditioner section; both at the S offsets), zero or (identity) the identity on
    spheres fixed to the world."""
    table, nt, spheres = tree_table(buf, h)
    if identity:
        out[:] = p
    else:
        out[:] = 0.0
    local = vector(buf, h, V_LOCAL)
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
    table, nt, spheres = tree_table(buf, h)
    sblk = x.whole(buf, h, x.S_SBLK)
    pblk = x.whole(buf, h, x.S_PBLK)
    e = vector(buf, h, V_R)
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
def dense_product(A, v, out):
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
    dense_product(A, work, out)
    for r in range(p.shape[0]):
        out[r] += p[r]


@njit(**x.JIT)
def _norm(v):
    return math.sqrt(_dot(v, v))


@njit(**x.JIT)
def _residual(buf, h, A, b, y, r, work):
    """r <- b - (I + A S) y; returns |r|."""
    _system_product(buf, h, A, y, r, work)
    for k in range(b.shape[0]):
        r[k] = b[k] - r[k]
    return _norm(r)


@njit(**x.JIT)
def _gmres(buf, h, A, b, y):
    """y <- (I + A S)^-1 b by right-preconditioned GMRES (module docstring); False when the
    true residual stays above TOLERANCE |b|."""
    m3 = b.shape[0]
    r, z = vector(buf, h, V_R), vector(buf, h, V_Z)
    w, work = vector(buf, h, V_W), vector(buf, h, V_WORK)
    basis = x.block(buf, h, x.S_KRYLOV, 0, KRYLOV + 1, m3)
    H = x.block(buf, h, x.S_HESS, 0, KRYLOV + 1, KRYLOV)
    rot = x.section(buf, h, x.S_GIVENS, 3 * KRYLOV + 1)
    cs, sn, gv = rot[:KRYLOV], rot[KRYLOV : 2 * KRYLOV], rot[2 * KRYLOV :]
    bnorm = _norm(b)
    _tree_apply(buf, h, x.whole(buf, h, x.S_PBLK), b, y, True)
    if bnorm == 0.0:
        return True
    for _cycle in range(CYCLES):
        beta = _residual(buf, h, A, b, y, r, work)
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
    return _residual(buf, h, A, b, y, r, work) <= TOLERANCE * bnorm


@njit(**x.JIT)
def _system_matrix(buf, h, A, B):
    """B <- I + A S (3n x 3n). S is block diagonal over the trees (zero on spheres fixed to the
    world), so a tree's columns of A S are A's columns of the tree's spheres times its S block:
    3n (3 n_t)^2 products per tree instead of a dense (3n)^3 product."""
    table, nt, spheres = tree_table(buf, h)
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
def solve_system(buf, h, A, b, y):
    """y <- (I + A S)^-1 b (module docstring). False when the system is singular."""
    if b.shape[0] <= DIRECT_MAX:
        return _direct(buf, h, A, b, y)
    if not _preconditioner(buf, h, A):
        return False
    return _gmres(buf, h, A, b, y) or _direct(buf, h, A, b, y)


@njit(**x.JIT)
def solve_inertia_form(buf, h, A, u, b, y):
    """y <- A v with v = J q'' the centres' accelerations, from (S^-1 + A) v = S^-1 u: the
    sphere system in inertia form (v = u - S y, y = A v), symmetric positive definite (S^-1 is
    the inertia the mechanism shows at the centres, A the fluid's share), so one
    square-root-free Cholesky of 3n x 3n and no product A S. Needs a symmetric S (Euler's or
    RK4's), every sphere in a tree and each tree's S block positive definite (every centre free
    to move in three directions). A singular or ill-conditioned S can still factor in round-off,
    so y is accepted only when the residual of (I + A S) y = b (b = A u) is below TOLERANCE |b|.
    Returns False (y then undefined) otherwise, and the caller solves the system itself."""
    table, nt, spheres = tree_table(buf, h)
    m3 = u.shape[0]
    if 3 * sum_tree_spheres(table, nt) != m3:
        return False  # a sphere fixed to the world
    sblk, pblk = x.whole(buf, h, x.S_SBLK), x.whole(buf, h, x.S_PBLK)
    K = x.block(buf, h, x.S_B, 0, m3, m3)
    rhs, col = vector(buf, h, V_R), vector(buf, h, V_Z)
    for r in range(m3):
        for c in range(m3):
            K[r, c] = A[r, c]
    for t in range(nt):
        base = 1 + T.TREE_WORDS * t
        first, ns, off = table[base + T.T_SPH], table[base + T.T_NSPH], table[base + T.T_S]
        mt = 3 * ns
        if ns == 1:  # one sphere: S_t^-1 in closed form, into the preconditioner's unused place
            s = spheres[first]
            if not spd3_inverse(sblk, off, pblk):
                return False
            for r in range(3):
                acc = 0.0
                for c in range(3):
                    K[3 * s + r, 3 * s + c] += pblk[off + 3 * r + c]
                    acc += pblk[off + 3 * r + c] * u[3 * s + c]
                rhs[3 * s + r] = acc
            continue
        F = x.block(buf, h, x.S_PBLK, off, mt, mt)  # the preconditioner's place, unused here
        for r in range(mt):
            for c in range(mt):
                F[r, c] = sblk[off + r * mt + c]
        if not cholesky_factor(F):
            return False
        e = col[:mt]
        for c in range(mt + 1):  # the columns of S_t^-1 into K, then S_t^-1 u_t into rhs
            for r in range(mt):
                if c < mt:
                    e[r] = 1.0 if r == c else 0.0
                else:
                    e[r] = u[3 * spheres[first + r // 3] + r % 3]
            cholesky_backsolve(F, e)
            for r in range(mt):
                row = 3 * spheres[first + r // 3] + r % 3
                if c < mt:
                    K[row, 3 * spheres[first + c // 3] + c % 3] += e[r]
                else:
                    rhs[row] = e[r]
    if not cholesky_solve(K, rhs):
        return False
    dense_product(A, rhs, y)
    r, work = vector(buf, h, V_W), vector(buf, h, V_WORK)
    return _residual(buf, h, A, b, y, r, work) <= TOLERANCE * _norm(b)


@njit(**x.JIT)
def sum_tree_spheres(table, nt):
    """The number of spheres in the fluid trees (the others are fixed to the world)."""
    total = 0
    for t in range(nt):
        total += table[1 + T.TREE_WORDS * t + T.T_NSPH]
    return total
