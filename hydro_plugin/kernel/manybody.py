"""The many-body fluid inertia A(P) of N spheres and its velocity terms, compiled (issue 11).

The converged counterpart of :func:`hydro_plugin.kernel.pairs.pair_terms` for three or more
spheres: the multipole solution of :mod:`hydro_plugin.exact.multipole` (same equations, same
unknowns) at a fixed degree L, with no allocation, so the engine plugin can run it every step.
:func:`manybody_terms` fills A = A_0 + A(P) (T = 1/2 V.A V) and g = -(dA/dt) V + dT/dP.

Method, in units of the largest radius ell (A = rho ell^3 A_s, g = rho ell^2 g_s):

- The system S X = X0, S = I - M (blocks :mod:`hydro_plugin.kernel.manybody_tables`), for the
  3N unit velocities at once, by block Gauss-Seidel over the spheres. D S is symmetric
  positive definite (D of manybody_tables) and the reflection operator M is small away from
  contact (spectral radius 0.07 for three spheres 2.5 radii apart), so a sweep gains about a
  decade. Warm start: the scratch keeps the solutions at the last two centres P_1, P_2, and the
  sweeps start from the secant prediction X_2 + alpha (X_2 - X_1), alpha the projection of
  P - P_2 on P_2 - P_1 (first-order exact along a smooth path, as the steps of a run are).
- The energy functional is B = 4 pi D X0, so A_s - A_0 = 4 pi (X - X0)^T D X0, symmetric.
- Forces from the exact derivative of the truncated system (multipole.added_mass_gradient):
  the adjoint of S is D S D^-1, so with x_V = X V,
      dT/dQ^{ij}    = 4 pi (D_i x_V,i) . (dM^{ij}/dQ) x_V,j    (Q = c_j - c_i, each pair once),
      ((dA/dt) V)_k = 4 pi X_k . D (dM/dt) x_V,  dM^{ij}/dt = (v_j - v_i) . dM^{ij}/dQ,
  no extra solve: the first is the dual table of the pair contracted with the gradient
  tables, the second one block per pair applied to x_V.

With a reduction (:mod:`hydro_plugin.kernel.reduction`, the last argument), each pair within
its reach gains -C(Q): C^{ij} is added to the stored block, C^{ii} and C^{jj} to per-sphere
diagonal blocks that the sweeps treat by Gauss-Seidel within the block, and the forces and
(dA/dt) V gain C's terms in the same formulas (reduction.forces).

Overlapping spheres are not held at contact here: the truncated system at degree L is evaluated
as it is (smooth in P, forces consistent with its energy); the multipole series itself needs
separated spheres, so a caller holds or refuses such states.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.manybody_solve import (
    isolated_solution,
    pair_index,
    sweep_solve,
    warm_start,
)
from hydro_plugin.kernel.manybody_tables import (
    accumulate_dual,
    fill_block,
    fill_coefficients,
    gradient_tables,
    irregular_table,
    radial_scales,
    table_size,
)
from hydro_plugin.kernel.pairs import MIN_SEPARATION_FRACTION
from hydro_plugin.kernel.reduction import fill, forces, function_count, functions, to_u

#: Default relative tolerance on the Gauss-Seidel update of the solution.
SOLVE_TOL = 1e-13
_HEADER = 8  # [L, n, solutions kept (0, 1, 2), sweeps of the last call, closest pair, ...]


@kernel
def _offsets(n, L):
    """Start of each work array in the scratch (a tuple, no allocation), the last entry its
    total length: 0-3 cp, cm, ip, im; 4-5 degree, weight; 6 D; 7 blocks; 8 X; 9-10 sweep rows;
    11 x_V; 12 (dM/dt) x_V; 13 u; 14 Y; 15 dY; 16 dual table; 17 dY along r'; 18 one block;
    19-20 radial scales; 21 scaled radii and centres; 22 the previous X; 23 P_1, P_2;
    24 each sphere's reduction block (C^{ii} summed over its pairs); 25 whether it has one;
    26 t, dt/dd, u, du/dd of one pair's reduction (kernel.reduction)."""
    K = L * (L + 2)
    K2 = K * K
    T2 = 2 * table_size(L)
    o1 = _HEADER + K2
    o2 = o1 + K2
    o3 = o2 + K2
    o4 = o3 + K2
    o5 = o4 + K
    o6 = o5 + K
    o7 = o6 + n * K
    o8 = o7 + (n * (n - 1) // 2) * K2
    o9 = o8 + n * K * 3 * n
    o10 = o9 + K * 3 * n
    o11 = o10 + K * 3 * n
    o12 = o11 + n * K
    o13 = o12 + n * K
    o14 = o13 + K
    o15 = o14 + T2
    o16 = o15 + 3 * T2
    o17 = o16 + T2
    o18 = o17 + T2
    o19 = o18 + K2
    o20 = o19 + K
    o21 = o20 + K
    o22 = o21 + 4 * n
    o23 = o22 + n * K * 3 * n
    o24 = o23 + 6 * n
    o25 = o24 + n * K2
    o26 = o25 + n
    o27 = o26 + 12 * function_count(L)
    return (_HEADER, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14, o15, o16,
            o17, o18, o19, o20, o21, o22, o23, o24, o25, o26, o27)  # fmt: skip


@kernel
def scratch_size(n, L):
    """Length of the float64 scratch :func:`manybody_terms` needs for n spheres at degree L
    (about (n (n - 1) / 2 + 6) (L (L + 2))^2 + 6 n^2 L (L + 2) numbers; 8.1 MB for n = 8,
    L = 12)."""
    return _offsets(n, L)[27]


@kernel
def tables_for(n, L, o, scratch):
    """The degree tables of the scratch made for n spheres at degree L, unless they are
    already (a scratch of another n or L: its kept solutions are dropped then)."""
    if scratch[0] != L or scratch[1] != n:
        cp, cm, ip = scratch[o[0] : o[1]], scratch[o[1] : o[2]], scratch[o[2] : o[3]]
        im, degree, weight = scratch[o[3] : o[4]], scratch[o[4] : o[5]], scratch[o[5] : o[6]]
        fill_coefficients(L, cp, cm, ip, im, degree, weight)
        scratch[0], scratch[1], scratch[2] = L, n, 0.0


@kernel
def _build(n, L, Rs, Ps, o, scratch, red):
    """D (per sphere and unknown) and the stored blocks M^{ij}, i < j, at the scaled centres,
    with the pairs' reductions of `red` (kernel.reduction; empty: none) added."""
    K = L * (L + 2)
    cp, cm = scratch[o[0] : o[1]], scratch[o[1] : o[2]]
    ip, im = scratch[o[2] : o[3]], scratch[o[3] : o[4]]
    degree, weight = scratch[o[4] : o[5]], scratch[o[5] : o[6]]
    D = scratch[o[6] : o[7]]
    Y = scratch[o[14] : o[15]]
    rs, cs = scratch[o[19] : o[20]], scratch[o[20] : o[21]]
    for s in range(n):
        for a in range(K):
            D[s * K + a] = weight[a] * (degree[a] + 1.0) / degree[a] * Rs[s]
    diag = scratch[o[24] : o[25]].reshape((n, K, K))
    has = scratch[o[25] : o[26]]
    has[:] = 0.0
    if red.shape[0] > 0:
        diag[:, :, :] = 0.0
    F = function_count(L)
    w = scratch[o[26] : o[27]]
    t, dt, u, du = w[: 3 * F], w[3 * F : 6 * F], w[6 * F : 9 * F], w[9 * F :]
    for i in range(n):
        for j in range(i + 1, n):
            start = o[7] + pair_index(n, i, j) * K * K
            blk = scratch[start : start + K * K].reshape((K, K))
            q0, q1 = Ps[3 * j] - Ps[3 * i], Ps[3 * j + 1] - Ps[3 * i + 1]
            q2 = Ps[3 * j + 2] - Ps[3 * i + 2]
            irregular_table(L, q0, q1, q2, Y)
            radial_scales(L, Rs[i], Rs[j], degree, rs, cs)
            fill_block(cp, cm, ip, im, rs, cs, Y, blk)
            if red.shape[0] == 0:
                continue
            d = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
            if functions(red, pair_index(n, i, j), Rs[i] + Rs[j], d, t, dt):
                to_u(red, d, t, dt, u, du)
                fill(red, u, Y, diag[i], blk, diag[j])
                has[i] = has[j] = 1.0


@kernel
def manybody_terms(rho, radii, P, V, L, A, g, scratch, tol, red):
    """Fill A (3n, 3n) with A_0 + A(P) and g (3n,) with -(dA/dt) V + dT/dP, many-body, degree L.

    The same contract as :func:`hydro_plugin.kernel.pairs.pair_terms` (T = 1/2 V.A V, sphere s
    at [3s, 3s + 3), A symmetric); scratch is a float64 array of :func:`scratch_size` (n, L)
    entries, zeros at first use (the degree tables are built then, and whenever n or L change);
    it carries the solution to the next call as a warm start. tol: relative change of the
    solution at which the sweeps stop. red: the close pairs' reduction
    (:func:`hydro_plugin.kernel.reduction.pack` for these radii and L; empty: none). Returns
    -1, or the index (pairs (i, j), i < j, in order) of the first pair whose centres coincide,
    or of the closest pair when the solve fails or gives an A or g that is not finite (spheres
    too deep in contact for degree L); scratch[3] holds the sweeps used (-1: failed), scratch[4]
    the closest pair."""
    n = radii.shape[0]
    K = L * (L + 2)
    m3 = 3 * n
    o = _offsets(n, L)
    closest, p_closest = np.inf, 0
    for i in range(n):
        for j in range(i + 1, n):
            d = 0.0
            for k in range(3):
                d += (P[3 * j + k] - P[3 * i + k]) ** 2
            d = math.sqrt(d)
            if not d > MIN_SEPARATION_FRACTION * (radii[i] + radii[j]):
                return pair_index(n, i, j)
            if d / (radii[i] + radii[j]) < closest:
                closest, p_closest = d / (radii[i] + radii[j]), pair_index(n, i, j)
    scratch[4] = p_closest
    tables_for(n, L, o, scratch)
    ell = 0.0
    for s in range(n):
        ell = max(ell, radii[s])
    Rs = scratch[o[21] : o[21] + n]
    Ps = scratch[o[21] + n : o[22]]
    for s in range(n):
        Rs[s] = radii[s] / ell
    for k in range(m3):
        Ps[k] = P[k] / ell
    X = scratch[o[8] : o[9]].reshape((n * K, m3))
    warm_start(n, K, Ps, X, scratch[o[22] : o[23]], scratch[o[23] : o[24]], Rs, scratch)
    _build(n, L, Rs, Ps, o, scratch, red)
    sweeps = sweep_solve(n, L, Rs, o, scratch, tol)
    scratch[3] = sweeps
    if sweeps < 0:
        scratch[2] = 0.0
        return p_closest
    scratch[2] = min(scratch[2] + 1.0, 2.0)
    _assemble(rho, ell, n, L, Rs, Ps, V, A, g, o, scratch, red)
    if not finite(A, g):  # spheres far inside each other: refused, not NaN
        scratch[2], scratch[3] = 0.0, -1.0  # no warm start from it
        return p_closest
    return -1


@kernel
def finite(A, g):
    """Whether every entry of A and g is finite."""
    for k in range(g.shape[0]):
        if not math.isfinite(g[k]):
            return False
        for c in range(g.shape[0]):
            if not math.isfinite(A[k, c]):
                return False
    return True


@kernel
def _assemble(rho, ell, n, L, Rs, Ps, V, A, g, o, scratch, red):
    """A and g from the solved X (the formulas of the module docstring)."""
    K = L * (L + 2)
    m3 = 3 * n
    cp, cm = scratch[o[0] : o[1]], scratch[o[1] : o[2]]
    ip, im = scratch[o[2] : o[3]], scratch[o[3] : o[4]]
    degree = scratch[o[4] : o[5]]
    D = scratch[o[6] : o[7]]
    X = scratch[o[8] : o[9]].reshape((n * K, m3))
    Y, dY = scratch[o[14] : o[15]], scratch[o[15] : o[16]].reshape((3, o[15] - o[14]))
    G, dYr = scratch[o[16] : o[17]], scratch[o[17] : o[18]]
    tmp = scratch[o[18] : o[19]].reshape((K, K))
    rs, cs = scratch[o[19] : o[20]], scratch[o[20] : o[21]]
    u = scratch[o[13] : o[14]]
    four_pi = 4.0 * math.pi
    for r in range(m3):
        for s in range(n):
            for c in range(3):
                acc = 0.0
                for a in range(3):
                    x0 = isolated_solution(a, c, Rs[s])
                    if x0 != 0.0:
                        q = s * K + a
                        own = isolated_solution(a, r - 3 * s, Rs[s]) if r // 3 == s else 0.0
                        acc += (X[q, r] - own) * D[q] * x0
                A[r, 3 * s + c] = four_pi * acc
    for r in range(m3):
        for c in range(r + 1, m3):
            A[r, c] = A[c, r] = 0.5 * (A[r, c] + A[c, r])
    scale_A = rho * ell**3
    for r in range(m3):
        for c in range(m3):
            A[r, c] *= scale_A
        A[r, r] += scale_A * (2.0 / 3.0) * math.pi * Rs[r // 3] ** 3
    xV = scratch[o[11] : o[12]]
    y = scratch[o[12] : o[13]]
    for q in range(n * K):
        acc = 0.0
        for c in range(m3):
            acc += X[q, c] * V[c]
        xV[q] = acc
        y[q] = 0.0
    dT = scratch[o[9] : o[9] + m3]  # the solve's work rows are free now
    for k in range(m3):
        dT[k] = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            irregular_table(L, Ps[3 * j] - Ps[3 * i], Ps[3 * j + 1] - Ps[3 * i + 1],
                            Ps[3 * j + 2] - Ps[3 * i + 2], Y)  # fmt: skip
            gradient_tables(L, Y, dY)
            radial_scales(L, Rs[i], Rs[j], degree, rs, cs)
            for a in range(K):
                u[a] = D[i * K + a] * xV[i * K + a]
            accumulate_dual(cp, cm, ip, im, rs, cs, u, xV[j * K : (j + 1) * K], G)
            rd = (V[3 * j] - V[3 * i], V[3 * j + 1] - V[3 * i + 1], V[3 * j + 2] - V[3 * i + 2])
            for t in range(G.shape[0]):
                dYr[t] = rd[0] * dY[0, t] + rd[1] * dY[1, t] + rd[2] * dY[2, t]
            for c in range(3):
                f = 0.0
                for t in range(G.shape[0]):
                    f += G[t] * dY[c, t]
                dT[3 * j + c] += four_pi * f
                dT[3 * i + c] -= four_pi * f
            fill_block(cp, cm, ip, im, rs, cs, dYr, tmp)  # dM^{ij}/dt
            for a in range(K):
                acc = 0.0
                for b in range(K):
                    acc += tmp[a, b] * xV[j * K + b]
                    y[j * K + b] += tmp[a, b] * u[a] / D[j * K + b]
                y[i * K + a] += acc
            if red.shape[0] > 0:
                _reduction_terms(red, n, L, i, j, Rs, Ps, rd, Y, dY, dYr, u, xV, D, y, dT, o,
                                 scratch)  # fmt: skip
    scale_g = rho * ell**2
    for k in range(m3):
        acc = 0.0
        for q in range(n * K):
            acc += X[q, k] * D[q] * y[q]
        g[k] = scale_g * (dT[k] - four_pi * acc)


@kernel
def _reduction_terms(red, n, L, i, j, Rs, Ps, rd, Y, dY, dYr, Dxi, xV, D, y, dT, o, scratch):
    """The pair's reduction in dT/dQ and in y = (dS/dt) x_V (kernel.reduction), if it has one
    at this distance; Y, dY, dYr are the pair's tables, Dxi = D_i x_V,i."""
    K = L * (L + 2)
    F = function_count(L)
    w = scratch[o[26] : o[27]]
    t, dt, uf, du = w[: 3 * F], w[3 * F : 6 * F], w[6 * F : 9 * F], w[9 * F :]
    q0, q1 = Ps[3 * j] - Ps[3 * i], Ps[3 * j + 1] - Ps[3 * i + 1]
    q2 = Ps[3 * j + 2] - Ps[3 * i + 2]
    d = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    if not functions(red, pair_index(n, i, j), Rs[i] + Rs[j], d, t, dt):
        return
    to_u(red, d, t, dt, uf, du)
    e0, e1, e2 = q0 / d, q1 / d, q2 / d
    xi, xj = xV[i * K : (i + 1) * K], xV[j * K : (j + 1) * K]
    Dxj = scratch[o[18] : o[18] + K]  # the block work array is free here
    for a in range(K):
        Dxj[a] = D[j * K + a] * xj[a]
    vq = rd[0] * e0 + rd[1] * e1 + rd[2] * e2
    f = forces(red, uf, du, Y, dY, dYr, e0, e1, e2, vq, Dxi, xi, Dxj, xj, D[j * K : (j + 1) * K],
               y[i * K : (i + 1) * K], y[j * K : (j + 1) * K])  # fmt: skip
    four_pi = 4.0 * math.pi
    for c in range(3):
        dT[3 * j + c] += four_pi * f[c]
        dT[3 * i + c] -= four_pi * f[c]


#: No reduction (:func:`manybody_terms`' last argument).
NO_REDUCTION = np.zeros(0)


def manybody_scratch(n: int, L: int) -> np.ndarray:
    """A fresh scratch for :func:`manybody_terms` (n spheres, degree L)."""
    return np.zeros(int(scratch_size(n, L)))


def evaluate_with(terms, rho: float, radii, P, V, L: int, scratch, *args) -> tuple:
    """(A, g, sweeps) of the many-body kernel `terms` (the arguments of :func:`manybody_terms`,
    then `args`) with fresh A and g (Python API, tests, scripts); scratch None: a fresh one of
    :func:`scratch_size`. Raises ValueError naming the pair if the kernel refuses the
    configuration."""
    radii = np.ascontiguousarray(radii, dtype=float)
    P = np.ascontiguousarray(P, dtype=float).ravel()
    V = np.ascontiguousarray(V, dtype=float).ravel()
    n = radii.shape[0]
    if P.shape != (3 * n,) or V.shape != (3 * n,):
        raise ValueError(f"P and V must have 3n = {3 * n} entries, got {P.shape}, {V.shape}")
    A, g = np.zeros((3 * n, 3 * n)), np.zeros(3 * n)
    scratch = manybody_scratch(n, L) if scratch is None else scratch
    status = terms(rho, radii, P, V, L, A, g, scratch, *args)
    if status >= 0:
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        i, j = pairs[status]
        raise ValueError(
            f"the many-body solve refused spheres {i} and {j} (coincident centres, or too close "
            f"for degree L={L})"
        )
    return A, g, int(scratch[3])


def evaluate(rho: float, radii, P, V, L: int, scratch: np.ndarray | None = None) -> tuple:
    """(A, g, sweeps) of :func:`manybody_terms` (:func:`evaluate_with`)."""
    return evaluate_with(manybody_terms, rho, radii, P, V, L, scratch, SOLVE_TOL, NO_REDUCTION)
