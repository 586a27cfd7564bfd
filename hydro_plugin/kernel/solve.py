"""Generalized fluid terms and the coupled solve (the scheme of docs/design.md).

With the sphere-centre Jacobian J (3n, nv), V = J q', the generalized fluid inertia is
A_q = J^T A J and the generalized velocity force G_q = J^T g; the fluid's generalized force at
acceleration q'' is -A_q q'' + G_q. The equations of motion of bodies and fluid together are

    (M_eff + A_q) q'' = f + G_q,

M_eff being the matrix MuJoCo's integrator solves with (M, or M + h diag(damping) for Euler) and
f every other smooth force. :func:`coupled_solve` solves them; the engine plugin then returns
tau = G_q - A_q q''*, with which MuJoCo's own solve M_eff q'' = f + tau reproduces q''* exactly.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.kernel.jit import inline, kernel


@kernel
def jacobian_nonzeros(J, nz):
    """The nonzero entries of J (3n, nv) as triples (row, column, value) into nz (3 per entry,
    at most 3 J.size); returns their count. A dof moves a few centre coordinates at most, so
    J^T A J over them costs a few products (the plugin keeps them while J is constant)."""
    m3, nv = J.shape
    count = 0
    for r in range(m3):
        for a in range(nv):
            if J[r, a] != 0.0:
                nz[3 * count] = r
                nz[3 * count + 1] = a
                nz[3 * count + 2] = J[r, a]
                count += 1
    return count


@kernel
def generalized_of(nz, count, A, g, A_q, G_q):
    """A_q = J^T A J and G_q = J^T g from J's nonzeros (:func:`jacobian_nonzeros`)."""
    A_q[:, :] = 0.0
    G_q[:] = 0.0
    for p in range(count):
        r, a, v = int(nz[3 * p]), int(nz[3 * p + 1]), nz[3 * p + 2]
        G_q[a] += v * g[r]
        for q in range(count):
            s, b = int(nz[3 * q]), int(nz[3 * q + 1])
            A_q[a, b] += v * A[r, s] * nz[3 * q + 2]


@kernel
def generalized(J, A, g, A_q, G_q):
    """A_q = J^T A J (nv, nv) and G_q = J^T g (nv,)."""
    nz = np.empty(3 * J.size)
    generalized_of(nz, jacobian_nonzeros(J, nz), A, g, A_q, G_q)


@inline
def velocity_product(A, c, g):
    """g <- g - A c: the fluid force of the centres' velocity-product acceleration c = J' q'.

    The centres accelerate as J q'' + J' q'; the fluid's force on them is -A (J q'' + c) + g, so
    with c folded into g the generalized force stays -A_q q'' + J^T g (zero c for slide chains)."""
    m3 = c.shape[0]
    for r in range(m3):
        acc = 0.0
        for s in range(m3):
            acc += A[r, s] * c[s]
        g[r] -= acc


@kernel
def cholesky_factor(H):
    """H <- its Cholesky factor L (lower triangle; the diagonal holds the reciprocals 1/L_jj),
    for symmetric positive definite H. Returns False when H is not positive definite."""
    n = H.shape[0]
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= H[j, k] * H[j, k]
        if not s > 0.0:
            return False
        inv = 1.0 / math.sqrt(s)
        H[j, j] = inv
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= H[i, k] * H[j, k]
            H[i, j] = s * inv
    return True


@kernel
def spd3_inverse(S, off, out):
    """out[off : off + 9] <- the inverse of the symmetric 3 x 3 block S[off : off + 9] (row-major,
    both), by its adjugate: a one-sphere tree's block of the sphere-space solve, where a
    Cholesky factorization and three back-substitutions cost several times more. Returns False
    (out undefined) unless the block is positive definite (Sylvester: its leading minors)."""
    a, b, c = S[off], S[off + 1], S[off + 2]
    e, f, i = S[off + 4], S[off + 5], S[off + 8]
    c00, c01, c02 = e * i - f * f, c * f - b * i, b * f - c * e
    c11, c12, c22 = a * i - c * c, b * c - a * f, a * e - b * b
    det = a * c00 + b * c01 + c * c02
    if not (a > 0.0 and c22 > 0.0 and det > 0.0):
        return False
    inv = 1.0 / det
    out[off], out[off + 1], out[off + 2] = c00 * inv, c01 * inv, c02 * inv
    out[off + 3], out[off + 4], out[off + 5] = c01 * inv, c11 * inv, c12 * inv
    out[off + 6], out[off + 7], out[off + 8] = c02 * inv, c12 * inv, c22 * inv
    return True


@kernel
def cholesky_forward(L, x):
    """x <- L^-1 x with L from :func:`cholesky_factor` (forward substitution): with
    H = L L^T, y^T H^-1 z = (L^-1 y).(L^-1 z)."""
    n = x.shape[0]
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s * L[i, i]


@kernel
def cholesky_backsolve(L, x):
    """x <- H^-1 x with L from :func:`cholesky_factor` (forward then backward substitution)."""
    n = x.shape[0]
    cholesky_forward(L, x)
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s * L[i, i]


@kernel
def cholesky_solve(H, x):
    """Solve H y = x in place (x <- y) for symmetric positive definite H, overwritten by its
    square-root-free Cholesky factors H = L D L^T: unit L below the diagonal, 1/D on it, and
    L D above it (H's upper triangle is not read). No square roots and no divisions but the n
    reciprocals lie on the dependency chain of a small factorization, which the plugin does at
    every evaluation. Returns False (x undefined) when H is not positive definite."""
    n = H.shape[0]
    for j in range(n):
        dj = H[j, j]
        for k in range(j):
            dj -= H[j, k] * H[k, j]  # L_jk (L_jk D_k)
        if not dj > 0.0:
            return False
        inv = 1.0 / dj
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= H[i, k] * H[k, j]
            H[j, i] = s  # L_ij D_j
            H[i, j] = s * inv
        H[j, j] = inv
    for i in range(n):  # L z = x
        s = x[i]
        for k in range(i):
            s -= H[i, k] * x[k]
        x[i] = s
    for i in range(n - 1, -1, -1):  # L^T y = D^-1 z
        s = x[i] * H[i, i]
        for k in range(i + 1, n):
            s -= H[k, i] * x[k]
        x[i] = s
    return True


@inline
def _pivot(H, j):
    """Partial pivoting's row p >= j, the largest |H[p, j]|, and that magnitude."""
    p, big = j, abs(H[j, j])
    for i in range(j + 1, H.shape[0]):
        if abs(H[i, j]) > big:
            p, big = i, abs(H[i, j])
    return p, big


@kernel
def lu_factor(H, piv):
    """H <- its LU factors with partial pivoting (unit lower L below the diagonal, U on and
    above it); piv (float64 (n,)) receives the row interchanges (LAPACK's ipiv: row j was
    swapped with row piv[j] at step j). Returns False when H is singular."""
    n = H.shape[0]
    for j in range(n):
        piv[j] = j
        p, big = _pivot(H, j)
        if not big > 0.0:
            return False
        if p != j:
            for k in range(n):
                H[j, k], H[p, k] = H[p, k], H[j, k]
            piv[j] = p
        inv = 1.0 / H[j, j]
        for i in range(j + 1, n):
            w = H[i, j] * inv
            H[i, j] = w
            if w != 0.0:
                for k in range(j + 1, n):
                    H[i, k] -= w * H[j, k]
    return True


@kernel
def lu_backsolve(LU, piv, x):
    """x <- H^-1 x with LU and piv from :func:`lu_factor`."""
    n = x.shape[0]
    for j in range(n):
        p = int(piv[j])
        if p != j:
            x[j], x[p] = x[p], x[j]
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= LU[i, k] * x[k]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= LU[i, k] * x[k]
        x[i] = s / LU[i, i]


@kernel
def lu_solve(H, x, piv):
    """Solve H y = x in place (x <- y) for a general square H, overwritten by its LU factors
    (partial pivoting; piv, float64 (n,), receives the row interchanges). Returns False
    (x undefined) when H is singular."""
    if not lu_factor(H, piv):
        return False
    lu_backsolve(H, piv, x)
    return True


@kernel
def small_solve(H, x):
    """Solve H y = x in place (x <- y; H overwritten) by Gaussian elimination with partial
    pivoting, swapping the rows of H and x as it goes (no pivot record), for systems of a few
    unknowns; two unknowns by Cramer's rule, one division. Returns False when H is singular."""
    n = x.shape[0]
    if n == 2:
        det = H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]
        if not abs(det) > 0.0:
            return False
        inv = 1.0 / det
        x0 = (H[1, 1] * x[0] - H[0, 1] * x[1]) * inv
        x[1] = (H[0, 0] * x[1] - H[1, 0] * x[0]) * inv
        x[0] = x0
        return True
    for j in range(n):
        p, big = _pivot(H, j)
        if not big > 0.0:
            return False
        if p != j:
            for k in range(j, n):
                H[j, k], H[p, k] = H[p, k], H[j, k]
            x[j], x[p] = x[p], x[j]
        inv = 1.0 / H[j, j]
        for i in range(j + 1, n):
            w = H[i, j] * inv
            for k in range(j + 1, n):
                H[i, k] -= w * H[j, k]
            x[i] -= w * x[j]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= H[i, k] * x[k]
        x[i] = s / H[i, i]
    return True


@kernel
def coupled_solve(M_eff, A_q, f, G_q, qacc, tau, symmetric, piv):
    """qacc <- (M_eff + A_q)^-1 (f + G_q) and tau <- G_q - A_q qacc. M_eff is overwritten.

    M_eff is symmetric positive definite for Euler and RK4 (Cholesky); the implicit integrators'
    M - h D need not be (LU, `piv` its scratch). Returns False when the matrix is singular or,
    for Cholesky, not positive definite (a broken model or state)."""
    nv = f.shape[0]
    for a in range(nv):
        qacc[a] = f[a] + G_q[a]
        for b in range(nv):
            M_eff[a, b] += A_q[a, b]
    solved = cholesky_solve(M_eff, qacc) if symmetric else lu_solve(M_eff, qacc, piv)
    if not solved:
        return False
    for a in range(nv):
        acc = 0.0
        for b in range(nv):
            acc += A_q[a, b] * qacc[b]
        tau[a] = G_q[a] - acc
    return True
