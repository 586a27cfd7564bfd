"""The coupled solve while the integrator's matrix W stays fixed: slide-only models under Euler
or RK4 (the paper's models), without active constraints.

With slide joints alone M does not depend on q, the centre Jacobian J is constant, and W (M for
RK4, M + h diag(B) for Euler, :mod:`hydro_plugin.engine.integrator`) changes only when the model
is edited. The dense solve (W + J^T A J) q'' = r (r = f + G_q, G_q = J^T g) of
:func:`hydro_plugin.kernel.coupled_solve` can then go through the k nonzero rows R of J alone
(as in :mod:`hydro_plugin.engine.sphere_space`). With P = J_R W^-1 (k, nv), S = J_R W^-1 J_R^T
(k, k) and T = S^-1, the inertia W shows at the centres, and u = J_R q'' (the centres'
accelerations) solves

    u = P r - S A_RR u   =>   (T + A_RR) u = T P r = Q f + g_R,   tau = J_R^T (g_R - A_RR u),

because J's other rows are zero, P J_R^T = S and G_q = J_R^T g_R (so T P J_R^T g_R = g_R, and
G_q is never formed); Q = T P. Q and T are kept while W is, so an evaluation costs a k x nv
product and a k x k symmetric solve (k = 2 on a line, 4 in a plane) instead of J^T A J, W
(``mj_fullM``) and an nv x nv factorization. T + A_RR is positive definite exactly when the total
inertia W + J^T A J is (for u = J_R q, min q^T W q = u^T T u), so the solve fails where the dense
one does (A, the fluid's inertia less the ballast MuJoCo carries, need not be positive definite
itself).

Each evaluation compares W's inputs with the key that Q and T were built from: the integrator,
MuJoCo's sparse M (``d.M``, which ``mj_makeM`` recomputes at every step) and h B. An edit of
masses, armature, damping or the timestep thus rebuilds them at the next evaluation, and so does a
recomputed J (after ``mj_resetData``; J itself, on every path of the plugin, is computed once per
mjData while it is constant). P and T are inverses formed explicitly, so a W or an S whose
pivots spread beyond W_PIVOT_RATIO is left to the dense solve. H_WBUILDS counts the builds.
"""

from __future__ import annotations

import math

from numba import njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine.integrator import euler_damping, integrator_matrix, live_qvel
from hydro_plugin.kernel import cholesky_backsolve, cholesky_factor, cholesky_solve
from hydro_plugin.kernel.jit import inline

S_JNZ = I.S["jnz"]
S_WKEY, S_WROWS, S_WPOS = I.S["wkey"], I.S["wrows"], I.S["wpos"]
S_WP, S_WS, S_WK = I.S["wp"], I.S["ws"], I.S["wk"]
#: P = J_R W^-1 is formed explicitly, so its round-off grows with W's condition: a W whose
#: Cholesky pivots spread wider than this is left to the dense solve (H_WK = 0).
W_PIVOT_RATIO = 1e-6
#: With more nonzero rows than this (three spheres in the plane, or two in space, have k = 6)
#: the plugin does not try the k x k system: such a model takes the dense solve for good
#: (H_WFIXED cleared). At k = 6 the k x k system measured faster than the dense solve
#: (scripts/bench_step.py's three spheres); larger k was not measured.
MAX_ROWS = 6


@inline
def prepare(m, d, buf, h, integrator, nefc):
    """Whether this evaluation takes the fixed-W solve: a slide-only model under Euler or RK4
    without constraint rows, whose Q and T are current or are built now, for a W that is
    positive definite and well conditioned (W_PIVOT_RATIO). Otherwise the dense solve runs (and
    reports a W that is not positive definite)."""
    if h[I.H_WFIXED] == 0 or nefc != 0 or not (integrator == x.EULER or integrator == x.RK4):
        return False
    if not _current(m, d, buf, h, integrator) and not _build(m, d, buf, h, integrator):
        return False
    return h[I.H_WK] > 0


@inline
def _key(m, d, buf, h, integrator, store):
    """Whether W's inputs now (the integrator, MuJoCo's d.M, h B) equal the key that Q and T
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
        euler_damping(m, live_qvel(d, h), buf, h, B)
    step = x.f64(capi.address_of(m) + h[x.M_TIMESTEP])
    for a in range(nv):
        same &= key[1 + nc + a] == (step * B[a] if euler else 0.0)
    if store:
        key[0] = integrator
        key[1 : 1 + nc] = M
        for a in range(nv):
            key[1 + nc + a] = step * B[a] if euler else 0.0
    return same


@inline
def _current(m, d, buf, h, integrator):
    """Whether Q and T were built for this W (the module docstring's key)."""
    return h[I.H_WREADY] != 0 and _key(m, d, buf, h, integrator, False)


@njit(**x.JIT)
def _build(m, d, buf, h, integrator):
    """R, Q, T and the key, for the W of this evaluation (H_WK = 0: W or S too ill-conditioned,
    left to the dense solve). False if W is not positive definite (and nothing is kept)."""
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
    # symmetric for Euler and RK4
    integrator_matrix(m, d, buf, h, W, integrator, live_qvel(d, h), True)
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
    L = x.block(buf, h, S_WK, 0, k, k)  # (scratch until the first evaluation)
    L[:, :] = S
    if not cholesky_factor(L) or not _spread_within(L, k, W_PIVOT_RATIO):
        h[I.H_WK] = 0  # dependent or ill-conditioned centre rows: the dense solve
        h[I.H_WREADY] = 1
        h[I.H_WBUILDS] += 1
        return True
    T, column = S, x.section(buf, h, x.S_U, k)
    for i in range(k):  # T = S^-1, column by column
        column[:] = 0.0
        column[i] = 1.0
        cholesky_backsolve(L, column)
        T[:, i] = column
    for a in range(nv):  # P <- Q = S^-1 P, column by column
        column[:] = P[:, a]
        cholesky_backsolve(L, column)
        P[:, a] = column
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


@inline
def fixed_solve(m, d, buf, h, integrator, A, g, f, tau):
    """tau <- J_R^T (g_R - A_RR u), (T + A_RR) u = Q f + g_R (module docstring), from A and g
    (3n centre terms) and f (every other smooth force), once :func:`prepare` has accepted the
    evaluation. Returns False when T + A_RR is not positive definite (nor is the total
    inertia)."""
    nv, k = h[I.H_NV], h[I.H_WK]
    nz, count = x.whole(buf, h, S_JNZ), h[I.H_JNZ]
    rows = x.section(buf, h, S_WROWS, k)
    pos = x.section(buf, h, S_WPOS, count)
    Q = x.block(buf, h, S_WP, 0, k, nv)
    T = x.block(buf, h, S_WS, 0, k, k)
    K = x.block(buf, h, S_WK, 0, k, k)
    u = x.section(buf, h, x.S_U, k)
    y = x.section(buf, h, x.S_Y, k)
    for i in range(k):
        r = int(rows[i])
        acc = g[r]
        for a in range(nv):
            acc += Q[i, a] * f[a]
        u[i] = acc
        for j in range(k):
            K[i, j] = T[i, j] + A[r, int(rows[j])]
    if not cholesky_solve(K, u):  # (K overwritten)
        return False
    for i in range(k):  # the centres' fluid force g_R - A_RR u, then tau = J_R^T (g_R - A_RR u)
        r = int(rows[i])
        acc = g[r]
        for j in range(k):
            acc -= A[r, int(rows[j])] * u[j]
        y[i] = acc
    for a in range(nv):
        tau[a] = 0.0
    for p in range(count):
        tau[int(nz[3 * p + 1])] += nz[3 * p + 2] * y[int(pos[p])]
    return True
