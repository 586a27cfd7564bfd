"""The coupled solve while the integrator's matrix W stays fixed: slide-only models under Euler
or RK4 (the paper's models), without active constraints.

With slide joints alone M does not depend on q, the centre Jacobian J is constant, and W (M for
RK4, M + h diag(B) for Euler, :mod:`hydro_plugin.engine.integrator`) changes only when the model
is edited. The dense solve (W + J^T A J) q'' = r (r = f + G_q, G_q = J^T g) of
:func:`hydro_plugin.kernel.coupled_solve` can then go through the k nonzero rows R of J alone
(Woodbury's identity, as in :mod:`hydro_plugin.engine.sphere_space`). With P = J_R W^-1 (k, nv)
and S = J_R W^-1 J_R^T (k, k), both kept while W is,

    J_R q'' = P r - S y,   y = A_RR J_R q''   =>   (I + A_RR S) y = A_RR P r,
    tau = G_q - J_R^T y,

because J's other rows are zero, so J^T reads no other row of A J q''. With G_q = J_R^T g_R and
P J_R^T = S, P r = P f + S g_R and tau = J_R^T (g_R - y): G_q is never formed. An evaluation
then costs a k x nv product and a k x k solve (k = 2 on a line, 4 in a plane) instead of
J^T A J, W (``mj_fullM``) and an nv x nv factorization. As det(W + J^T A J) =
det W det(I + A_RR S), the k x k system is singular only where the total inertia is (A, the
fluid's inertia less the ballast MuJoCo carries, need not be positive definite itself).

Each evaluation compares W's inputs with the key that P and S were built from: the integrator,
MuJoCo's sparse M (``d.M``, which ``mj_makeM`` recomputes at every step) and h B. An edit of
masses, armature, damping or the timestep thus rebuilds them at the next evaluation, and so does a
recomputed J (after ``mj_resetData``; J itself, on every path of the plugin, is computed once per
mjData while it is constant). P is W^-1 formed explicitly, so a W whose pivots spread beyond
W_PIVOT_RATIO is left to the dense solve. H_WBUILDS counts the builds.
"""

from __future__ import annotations

import math

from numba import njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine.integrator import euler_damping, integrator_matrix
from hydro_plugin.kernel import cholesky_backsolve, cholesky_factor, small_solve

S_JNZ = I.S["jnz"]
S_WKEY, S_WROWS, S_WPOS = I.S["wkey"], I.S["wrows"], I.S["wpos"]
S_WP, S_WS, S_WK, S_WA = I.S["wp"], I.S["ws"], I.S["wk"], I.S["wa"]
#: P = J_R W^-1 is formed explicitly, so its round-off grows with W's condition: a W whose
#: Cholesky pivots spread wider than this is left to the dense solve (H_WK = 0).
W_PIVOT_RATIO = 1e-6
#: With more nonzero rows than this, the k x k system (k^3 products to form) measured no faster
#: than the dense solve (scripts/bench_step.py: three spheres in the plane, k = 6), so such a
#: model takes the dense solve for good (H_WFIXED cleared).
MAX_ROWS = 4


@njit(**x.JIT)
def prepare(m, d, buf, h, integrator, nefc):
    """Whether this evaluation takes the fixed-W solve: a slide-only model under Euler or RK4
    without constraint rows, whose P and S are current or are built now, for a W that is
    positive definite and well conditioned (W_PIVOT_RATIO). Otherwise the dense solve runs (and
    reports a W that is not positive definite)."""
    if h[I.H_WFIXED] == 0 or nefc != 0 or not (integrator == x.EULER or integrator == x.RK4):
        return False
    if not _current(m, d, buf, h, integrator) and not _build(m, d, buf, h, integrator):
        return False
    return h[I.H_WK] > 0


@njit(**x.JIT)
def _key(m, d, buf, h, integrator, store):
    """Whether W's inputs now (the integrator, MuJoCo's d.M, h B) equal the key that P and S
    were built from; with `store`, they become the key."""
    nv, nc = h[I.H_NV], h[I.H_WNC]
    key = x.section(buf, h, S_WKEY, 1 + nc + nv)
    M = x.f64s(x.i64(capi.address_of(d) + h[x.D_M]), nc)
    same = key[0] == integrator
    for i in range(nc):  # branch-free: it vectorizes
        same &= key[1 + i] == M[i]
    euler = integrator == x.EULER
    B = x.section(buf, h, x.S_DAMP, nv)
    if euler and (same or store):
        euler_damping(m, buf, h, B)
    step = x.f64(capi.address_of(m) + h[x.M_TIMESTEP])
    for a in range(nv):
        same &= key[1 + nc + a] == (step * B[a] if euler else 0.0)
    if store:
        key[0] = integrator
        key[1 : 1 + nc] = M
        for a in range(nv):
            key[1 + nc + a] = step * B[a] if euler else 0.0
    return same


@njit(**x.JIT)
def _current(m, d, buf, h, integrator):
    """Whether P and S were built for this W (the module docstring's key)."""
    return h[I.H_WREADY] != 0 and _key(m, d, buf, h, integrator, False)


@njit(**x.JIT)
def _build(m, d, buf, h, integrator):
    """R, P, S and the key, for the W of this evaluation (H_WK = 0: W too ill-conditioned, left
    to the dense solve). False if W is not positive definite (and nothing is kept)."""
    h[I.H_WREADY] = 0
    nv, n3 = h[I.H_NV], 3 * h[I.H_N]
    nz, count = x.whole(buf, h, S_JNZ), h[I.H_JNZ]
    rows = x.section(buf, h, S_WROWS, n3)  # R, in order of first appearance in J's nonzeros
    pos = x.section(buf, h, S_WPOS, count)
    k = 0
    for p in range(count):
        r = nz[3 * p]
        i = 0
        while i < k and rows[i] != r:
            i += 1
        if i == k:
            rows[k] = r
            k += 1
        pos[p] = i
    if k > MAX_ROWS:
        h[I.H_WFIXED] = 0
        h[I.H_WK] = 0
        return True
    W = x.block(buf, h, x.S_M, 0, nv, nv)
    integrator_matrix(m, d, buf, h, W, integrator)  # symmetric for Euler and RK4
    _key(m, d, buf, h, integrator, True)
    if not cholesky_factor(W):
        return False
    if not _spread_within(W, nv, W_PIVOT_RATIO):
        h[I.H_WK] = 0
        h[I.H_WREADY] = 1
        h[I.H_WBUILDS] += 1
        return True
    P = x.block(buf, h, S_WP, 0, k, nv)
    for i in range(k):  # P's rows: W^-1 J_R_i^T (W is symmetric)
        P[i, :] = 0.0
        for p in range(count):
            if pos[p] == i:
                P[i, int(nz[3 * p + 1])] = nz[3 * p + 2]
        cholesky_backsolve(W, P[i])
    S = x.block(buf, h, S_WS, 0, k, k)
    S[:, :] = 0.0
    for i in range(k):
        for p in range(count):
            S[i, int(pos[p])] += P[i, int(nz[3 * p + 1])] * nz[3 * p + 2]
    h[I.H_WK] = k
    h[I.H_WREADY] = 1
    h[I.H_WBUILDS] += 1
    return True


@njit(**x.JIT)
def _spread_within(L, n, ratio):
    """Whether the pivots L_ii^2 of a factor from kernel.cholesky_factor (its diagonal holds
    1 / L_ii) lie within `ratio` of each other."""
    small, large = math.inf, 0.0
    for i in range(n):
        pivot = 1.0 / L[i, i] ** 2
        small, large = min(small, pivot), max(large, pivot)
    return small > ratio * large


@njit(**x.JIT)
def fixed_solve(m, d, buf, h, integrator, A, g, f, tau):
    """tau <- G_q - J_R^T y = J_R^T (g_R - y) (module docstring), from A and g (3n centre
    terms) and f (every other smooth force), once :func:`prepare` has accepted the evaluation.
    Returns False when the k x k system is singular (the total inertia is not positive
    definite)."""
    nv, k = h[I.H_NV], h[I.H_WK]
    nz, count = x.whole(buf, h, S_JNZ), h[I.H_JNZ]
    rows = x.section(buf, h, S_WROWS, k)
    pos = x.section(buf, h, S_WPOS, count)
    P = x.block(buf, h, S_WP, 0, k, nv)
    S = x.block(buf, h, S_WS, 0, k, k)
    K = x.block(buf, h, S_WK, 0, k, k)
    A_RR = x.block(buf, h, S_WA, 0, k, k)
    z = x.section(buf, h, x.S_U, k)
    y = x.section(buf, h, x.S_Y, k)
    # z = P r with r = f + J_R^T g_R: P J_R^T = S, so z = P f + S g_R
    for i in range(k):
        acc = 0.0
        for a in range(nv):
            acc += P[i, a] * f[a]
        for j in range(k):
            acc += S[i, j] * g[int(rows[j])]
        z[i] = acc
        for j in range(k):
            A_RR[i, j] = A[int(rows[i]), int(rows[j])]
    for i in range(k):  # (I + A_RR S) y = A_RR z
        acc = 0.0
        for j in range(k):
            acc += A_RR[i, j] * z[j]
            s = 1.0 if i == j else 0.0
            for q in range(k):
                s += A_RR[i, q] * S[q, j]
            K[i, j] = s
        y[i] = acc
    if not small_solve(K, y):
        return False
    for i in range(k):  # the centres' fluid force g_R - y, then tau = J_R^T (g_R - y)
        y[i] = g[int(rows[i])] - y[i]
    for a in range(nv):
        tau[a] = 0.0
    for p in range(count):
        tau[int(nz[3 * p + 1])] += nz[3 * p + 2] * y[int(pos[p])]
    return True
