"""The sweeps of the many-body solve (kernel.manybody): warm start and block Gauss-Seidel.

S X = X0 for the 3n unit velocities at once (S = I - M - C, the blocks that
:func:`hydro_plugin.kernel.manybody._build` stores, read its docstring first), by block
Gauss-Seidel over the spheres, with Gauss-Seidel within a sphere's block where a pair's
reduction gives it a diagonal block C^{ii}; started from the secant prediction of the last two
solutions.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.kernel.jit import kernel

#: Sweeps after which the solve is called failed (the spheres are too close for the degree).
MAX_SWEEPS = 400


@kernel
def isolated_solution(a, c, R):
    """Isolated solution X0 (degree 1 of a sphere of radius R, unknown a < 3) for unit velocity
    along c: x0 = -R g / 2 with e.n = U_z Y_1^0 + 2 Re(g_1 Y_1^1), g_1 = (U_x - i U_y)/sqrt 2."""
    if a == 0 and c == 2:
        return -0.5 * R
    if a == 1 and c == 0:
        return -0.5 * R / math.sqrt(2.0)
    if a == 2 and c == 1:
        return 0.5 * R / math.sqrt(2.0)
    return 0.0


@kernel
def pair_index(n, i, j):
    """Index of the pair (i < j) in the order (0,1), (0,2), ..., (1,2), ..."""
    return i * n - i * (i + 1) // 2 + (j - i - 1)


@kernel
def warm_start(n, K, Ps, X, X1, P12, Rs, scratch):
    """The starting X of the sweeps: the isolated solutions (nothing kept), the last solution
    (one kept) or the secant prediction (two kept); shifts the kept solutions and centres."""
    m3 = 3 * n
    kept = scratch[2]
    if kept == 0.0:
        X[:, :] = 0.0
        for s in range(n):
            for a in range(3):
                for c in range(3):
                    X[s * K + a, 3 * s + c] = isolated_solution(a, c, Rs[s])
    alpha = 0.0
    if kept == 2.0:
        num, den = 0.0, 0.0
        for k in range(m3):
            step = P12[m3 + k] - P12[k]
            num += (Ps[k] - P12[m3 + k]) * step
            den += step * step
        if den > 0.0:
            alpha = min(2.0, max(-2.0, num / den))
    if kept > 0.0:
        for q in range(n * K):
            for c in range(m3):
                x = X[q, c]
                X[q, c] = x + alpha * (x - X1[q * m3 + c])
                X1[q * m3 + c] = x
    for k in range(m3):
        P12[k] = P12[m3 + k]
        P12[m3 + k] = Ps[k]


@kernel
def sweep_solve(n, L, Rs, o, scratch, tol):
    """X (n K, 3n) <- S^-1 X0 by block Gauss-Seidel from the X in the scratch; the number of
    sweeps, or -1 if MAX_SWEEPS did not reach the tolerance. Stops when the last update, or
    the error it predicts for the next one (ratio of successive updates), is below tol."""
    K = L * (L + 2)
    m3 = 3 * n
    D = scratch[o[6] : o[7]]
    X = scratch[o[8] : o[9]].reshape((n * K, m3))
    new = scratch[o[9] : o[10]].reshape((K, m3))
    acc = scratch[o[10] : o[11]].reshape((K, m3))
    diag = scratch[o[24] : o[25]].reshape((n, K, K))
    has = scratch[o[25] : o[26]]
    last = np.inf
    for sweep in range(1, MAX_SWEEPS + 1):
        change = 0.0
        big = 0.0
        for t in range(n):
            new[:, :] = 0.0
            acc[:, :] = 0.0
            for s in range(n):
                if s == t:
                    continue
                lo, hi = min(s, t), max(s, t)
                start = o[7] + pair_index(n, lo, hi) * K * K
                blk = scratch[start : start + K * K].reshape((K, K))
                if t < s:  # stored M^{ts}: new += M^{ts} X_s
                    for a in range(K):
                        for b in range(K):
                            mab = blk[a, b]
                            for c in range(m3):
                                new[a, c] += mab * X[s * K + b, c]
                else:  # M^{ts} = D_t^-1 (M^{st})^T D_s: acc += (M^{st})^T D_s X_s
                    for a in range(K):
                        for b in range(K):
                            mab = blk[a, b] * D[s * K + a]
                            for c in range(m3):
                                acc[b, c] += mab * X[s * K + a, c]
            for a in range(K):  # Gauss-Seidel within the block of I - C^{tt} too
                inv = 1.0 / D[t * K + a]
                for c in range(m3):
                    new[a, c] += acc[a, c] * inv
                    if a < 3:
                        new[a, c] += isolated_solution(a, c - 3 * t, Rs[t])
                if has[t] != 0.0:
                    for b in range(K):
                        cab = diag[t, a, b]
                        if b != a and cab != 0.0:
                            for c in range(m3):
                                new[a, c] += cab * X[t * K + b, c]
                    scale = 1.0 / (1.0 - diag[t, a, a])
                    for c in range(m3):
                        new[a, c] *= scale
                for c in range(m3):
                    v = new[a, c]
                    change = max(change, abs(v - X[t * K + a, c]))
                    big = max(big, abs(v))
                    X[t * K + a, c] = v
        # the error left is about change r / (1 - r), r = change / last (geometric sweeps)
        rate = change / last if sweep > 1 and last > 0.0 else 1.0
        last = change
        if change <= tol * big or (rate < 0.5 and change * rate <= 0.5 * tol * big):
            return sweep  # (NaN fails both tests: keep sweeping, then fail)

    return -1
