"""The pairs' near field in the many-body solve (variant ``exact``): each pair exact to contact.

At a fixed degree L the multipole solve of :mod:`hydro_plugin.kernel.manybody` is least
accurate where two spheres are close: the flow in their gap needs degrees of order
1/sqrt(gap), and at contact the motion that squeezes the gap converges only algebraically in L
(docs/exact.md). Most of that truncation error is the pair's own: two spheres alone at degree L
miss the same near field. The two-sphere table (:mod:`hydro_plugin.kernel.exact`) has it,
converged and held at contact. So the solve's energy is corrected pair by pair,

    T = 1/2 V.[A_L(P) + sum_(i<j) (A_ij(d) - A_ij,L(d))] V,

A_L the many-body solve at degree L, A_ij the pair's tabulated converged blocks, A_ij,L the
same pair alone at degree L (:func:`truncated_blocks`: the coaxial system of
:mod:`hydro_plugin.exact.coaxial` at degree L, the two-sphere case of the many-body truncation,
the same space and equations). For two spheres the sum is the table itself, at any L and down to
contact; for more, what is left is the many-body part of the truncation (a close pair's response
to the others' non-uniform flow), far smaller than the pair's own (measured in docs/exact.md and
tests/test_near_field.py). Each correction is a function of the pair's distance only, with its
exact d-derivative, added like a pair of :func:`hydro_plugin.kernel.pairs.pair_terms`: the forces
stay the exact derivatives of T, so energy and momentum are conserved as before.

Truncated pair (sphere i at the origin, j at d e): for azimuthal order m = 0 (along e) and 1
(across), degrees n = 1..L on each sphere, M^{ij}_nk = c^m_nk (R_i/d)^n (R_j/d)^(k+1) and
M^{ji}_nk = (-1)^(n+k) c^m_nk (R_j/d)^n (R_i/d)^(k+1), with
c^m_nk = (-1)^(k+m) n/(n+1) (n+k)!/sqrt((n-m)!(n+m)!(k-m)!(k+m)!) (coaxial._translation).
(I - M) x = x0 for unit velocities of i and of j; the excess is -4 pi R_s^2 (x - x0) at degree 1
of sphere s, and its derivative solves (I - M) x' = M' x, M'_nk = -(n + k + 1)/d M_nk.

With the pairs' reduction (:mod:`hydro_plugin.kernel.reduction`: each pair's high degrees up
to L_pair eliminated, so that it answers the other spheres' flow as well), the many-body solve
at L is the pair alone at L_pair, not at L, and so is the subtracted pair: its system gains the
pair-frame reduction C_m (m = 0, 1) of the same tables, and the correction becomes
A_ij(d) - A_ij,L_pair(d).

Packed data (:func:`pack`, one float64 array, read only, in the plugin's instance buffer):
[L, spheres, pairs, start of the reduction, start of each pair's table, length of each,
c^0 (L x L), c^1 (L x L), the tables (kernel.exact.pack form, one per radius pair), the
reduction (kernel.reduction.pack)].
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from hydro_plugin.exact.table import pair_blocks_of
from hydro_plugin.kernel.exact import exact_blocks
from hydro_plugin.kernel.exact import pack as pack_table
from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.manybody import SOLVE_TOL, evaluate_with, finite, manybody_terms
from hydro_plugin.kernel.manybody import scratch_size as manybody_size
from hydro_plugin.kernel.pairs import add_blocks, pair_force, separation
from hydro_plugin.kernel.reduction import function_count, functions, pair_frame_block
from hydro_plugin.kernel.reduction import pack as pack_reduction
from hydro_plugin.kernel.reduction_tables import drop_for
from hydro_plugin.kernel.solve import lu_backsolve, lu_factor


def _translation_coefficients(m: int, L: int) -> np.ndarray:
    """c^m_nk (n, k = 1..L) of the module docstring."""
    n = np.arange(1, L + 1, dtype=float)[:, None]
    k = np.arange(1, L + 1, dtype=float)[None, :]
    lg = np.vectorize(math.lgamma)
    log_c = lg(n + k + 1.0) - 0.5 * (lg(n - m + 1) + lg(n + m + 1) + lg(k - m + 1) + lg(k + m + 1))
    return (-1.0) ** (k + m) * (n / (n + 1.0)) * np.exp(log_c)


@lru_cache(maxsize=16)
def _packed(radii_key: tuple, L: int, tol: float, drop: float, centres_key=None) -> np.ndarray:
    radii = np.array(radii_key)
    n = len(radii)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    tables: dict[tuple, tuple[int, int]] = {}  # (R_i, R_j): (start, length) in the pack
    body: list[np.ndarray] = []
    offset = 4 + 2 * len(pairs) + 2 * L * L
    starts, lengths = [], []
    for i, j in pairs:
        key = (radii[i], radii[j])
        if key not in tables:
            t = pack_table(radii[i], radii[j], tol)
            tables[key] = (offset, t.size)
            body.append(t)
            offset += t.size
        starts.append(tables[key][0])
        lengths.append(tables[key][1])
    parts = [np.array([L, n, len(pairs), offset], dtype=float), np.array(starts, dtype=float),
             np.array(lengths, dtype=float), _translation_coefficients(0, L).ravel(),
             _translation_coefficients(1, L).ravel(), *body,
             pack_reduction(radii, L, drop, centres_key)]  # fmt: skip
    out = np.concatenate(parts)
    out.setflags(write=False)
    return out


#: The tables' tolerance for any declared tolerance above it: one table per radius ratio then
#: serves every model in a process (their interpolation error, about 1e-9, is the same).
TABLE_TOL = 1e-10


def pack(radii, L: int, tol: float, centres=None) -> np.ndarray:
    """The packed near-field data (module docstring) of spheres of `radii` (in the order the
    many-body kernel gets them) at degree L, tables at relative tolerance min(`tol`,
    TABLE_TOL), the pairs' reduction switched off where it is below a tenth of `tol`: one
    table per distinct radius ratio of a pair, built on first use in this process (one to three
    seconds each, so a model of many different radii takes that long to load) and then kept.
    With `centres`, only the pairs within the reduction's reach there get its tables
    (kernel.reduction.pack): for that configuration only."""
    if L < 1:
        raise ValueError(f"degree L must be at least 1, got {L}")
    radii_key = tuple(float(R) for R in np.asarray(radii, dtype=float))
    key = None if centres is None else tuple(map(tuple, np.reshape(centres, (-1, 3)).tolist()))
    return _packed(radii_key, int(L), min(float(tol), TABLE_TOL), drop_for(float(tol)), key)


@kernel
def work_size(L):
    """Float64 words :func:`truncated_blocks` needs: the 2L x 2L system, M^{ij}, M^{ji}, the
    pivots, two solutions, two derivatives and the powers; then t and dt/dd of a pair's
    reduction."""
    return 6 * L * L + 16 * L + 8 + 6 * function_count(L)


@kernel
def _reduced_entry(red, t, m, L, R_i, R_j, r, c):
    """Entry (r, c) of the pair-frame reduction C_m (kernel.reduction.pair_frame_block) of the
    functions t on the 2L x 2L system [i's degrees 1..L, j's]; C^{ji} by the symmetry of D S:
    C^{ji}(n, n') = D_i(n') C^{ij}(n', n) / D_j(n), D_s(n) = (n + 1)/n R_s."""
    n, n2 = r % L + 1, c % L + 1
    if r < L:
        return pair_frame_block(red, t, m, n, n2, 0 if c < L else 1)
    if c >= L:
        return pair_frame_block(red, t, m, n, n2, 2)
    back = pair_frame_block(red, t, m, n2, n, 1)
    return back * ((n2 + 1.0) / n2 * R_i) / ((n + 1.0) / n * R_j)


@kernel
def _mode(coef, L, R_i, R_j, d, work, red, t, dt, reduced, m):
    """The 2 x 2 excess of one azimuthal order m at degree L and its d-derivative (rho = 1):
    (e_ii, e_jj, e_ij, de_ii, de_jj, de_ij), e_ij the mean of the two off-diagonal entries;
    NaNs when the truncated system is singular. With `reduced`, the system includes the pair's
    reduction of the functions t (kernel.reduction.functions) and its derivative from dt."""
    K2 = 2 * L
    H = work[: K2 * K2].reshape((K2, K2))
    o = K2 * K2
    Mij = work[o : o + L * L].reshape((L, L))
    Mji = work[o + L * L : o + 2 * L * L].reshape((L, L))
    o += 2 * L * L
    piv = work[o : o + K2]
    X = work[o + K2 : o + 3 * K2].reshape((2, K2))
    dX = work[o + 3 * K2 : o + 5 * K2].reshape((2, K2))
    pw = work[o + 5 * K2 : o + 5 * K2 + 2 * (L + 2)].reshape((2, L + 2))
    qi, qj = R_i / d, R_j / d
    pw[0, 0] = pw[1, 0] = 1.0
    for n in range(1, L + 2):
        pw[0, n] = pw[0, n - 1] * qi
        pw[1, n] = pw[1, n - 1] * qj
    H[:, :] = 0.0
    for a in range(L):
        for b in range(L):
            c = coef[a * L + b]
            Mij[a, b] = c * pw[0, a + 1] * pw[1, b + 2]
            Mji[a, b] = (c if (a + b) % 2 == 0 else -c) * pw[1, a + 1] * pw[0, b + 2]
            H[a, L + b] = -Mij[a, b]
            H[L + a, b] = -Mji[a, b]
    for q in range(K2):
        H[q, q] = 1.0
    if reduced:  # H -= C_m
        for r in range(K2):
            for c in range(K2):
                H[r, c] -= _reduced_entry(red, t, m, L, R_i, R_j, r, c)
    nan = math.nan
    if not lu_factor(H, piv):
        return nan, nan, nan, nan, nan, nan
    for k in range(2):  # unit velocity of sphere i (k = 0) or j (k = 1): x0 at degree 1
        X[k, :] = 0.0
        X[k, k * L] = -0.5 * (R_i if k == 0 else R_j)
        lu_backsolve(H, piv, X[k])
        for a in range(L):  # M' x: M'_nk = -(n + k + 1)/d M_nk, n = a + 1, k = b + 1
            si, sj = 0.0, 0.0
            for b in range(L):
                f = -(a + b + 3.0) / d
                si += f * Mij[a, b] * X[k, L + b]
                sj += f * Mji[a, b] * X[k, b]
            dX[k, a] = si
            dX[k, L + a] = sj
        if reduced:  # + C_m' x
            for r in range(K2):
                for c in range(K2):
                    dX[k, r] += _reduced_entry(red, dt, m, L, R_i, R_j, r, c) * X[k, c]
        lu_backsolve(H, piv, dX[k])
    wi, wj = -4.0 * math.pi * R_i * R_i, -4.0 * math.pi * R_j * R_j
    e_ii = wi * (X[0, 0] + 0.5 * R_i)
    e_jj = wj * (X[1, L] + 0.5 * R_j)
    e_ij = 0.5 * (wi * X[1, 0] + wj * X[0, L])
    de_ii, de_jj = wi * dX[0, 0], wj * dX[1, L]
    de_ij = 0.5 * (wi * dX[1, 0] + wj * dX[0, L])
    return e_ii, e_jj, e_ij, de_ii, de_jj, de_ij


@kernel
def truncated_blocks(near, rho, R_i, R_j, d, work, pair):
    """The 12 numbers of :func:`hydro_plugin.kernel.coefficients.pair_blocks` for spheres i, j
    (the pair of index `pair`) alone, truncated at the degree L of `near` (:func:`pack`) and
    reduced as the many-body solve reduces them, not held at contact (the truncated system is
    smooth through it, as the many-body solve is)."""
    L = int(near[0])
    c0 = 4 + 2 * int(near[2])
    red = near[int(near[3]) :]
    F = function_count(L)
    rt0 = work.shape[0] - 6 * F
    t, dt = work[rt0 : rt0 + 3 * F], work[rt0 + 3 * F :]
    reduced = functions(red, pair, R_i + R_j, d, t, dt)
    a_i, a_j, c_x, da_i, da_j, dc_x = _mode(near[c0 : c0 + L * L], L, R_i, R_j, d, work, red,
                                            t, dt, reduced, 0)  # fmt: skip
    b_i, b_j, c_y, db_i, db_j, dc_y = _mode(near[c0 + L * L : c0 + 2 * L * L], L, R_i, R_j, d,
                                            work, red, t, dt, reduced, 1)  # fmt: skip
    values = (a_i, a_j, c_x, b_i, b_j, c_y)
    return pair_blocks_of(values, (da_i, da_j, dc_x, db_i, db_j, dc_y), rho, rho)


@kernel
def near_field_terms(rho, radii, P, V, near, A, g, work):
    """A and g (filled by the many-body solve at the degree of `near`) += the pairs'
    corrections of the module docstring. Returns -1, or the index of the first pair whose
    truncated two-sphere system is singular (spheres far inside each other)."""
    n = radii.shape[0]
    npairs = int(near[2])
    p = -1
    for i in range(n):
        bi = 3 * i
        vi0, vi1, vi2 = V[bi], V[bi + 1], V[bi + 2]
        vii = vi0 * vi0 + vi1 * vi1 + vi2 * vi2
        for j in range(i + 1, n):
            p += 1
            bj = 3 * j
            r0, r1, r2, d = separation(P, i, j)
            inv = 1.0 / d
            e0, e1, e2 = r0 * inv, r1 * inv, r2 * inv
            start = int(near[4 + p])
            table = near[start : start + int(near[4 + npairs + p])]
            ex = exact_blocks(table, rho, radii[i], radii[j], d)
            tr = truncated_blocks(near, rho, radii[i], radii[j], d, work, p)
            if not math.isfinite(tr[0]):
                return p
            blocks = (
                ex[0] - tr[0], ex[1] - tr[1], ex[2] - tr[2], ex[3] - tr[3],
                ex[4] - tr[4], ex[5] - tr[5], ex[6] - tr[6], ex[7] - tr[7],
                ex[8] - tr[8], ex[9] - tr[9], ex[10] - tr[10], ex[11] - tr[11],
            )  # fmt: skip
            add_blocks(A, bi, bj, blocks, e0, e1, e2, True)
            vj0, vj1, vj2 = V[bj], V[bj + 1], V[bj + 2]
            f = pair_force(blocks, e0, e1, e2, inv, vi0, vi1, vi2, vii, vj0, vj1, vj2)
            for k in range(3):
                g[bi + k] += f[k]
                g[bj + k] += f[3 + k]
    return -1


@kernel
def scratch_size(n, L):
    """Float64 words of the scratch of :func:`corrected_terms`: the many-body solve's
    (:func:`hydro_plugin.kernel.manybody.scratch_size`), then the near field's work."""
    return manybody_size(n, L) + work_size(L)


@kernel
def corrected_terms(rho, radii, P, V, L, A, g, scratch, tol, near):
    """:func:`hydro_plugin.kernel.manybody.manybody_terms` (same arguments, status and scratch
    header) with the pairs' near field of `near` (:func:`pack` at degree L) added; an empty
    `near` leaves the solve as it is. A singular truncated pair is reported like a solve that
    did not converge (scratch[3] = -1, the pair's index returned); so are an A or g that is
    not finite (spheres far inside each other: the closest pair), and a `near` packed for
    another degree or number of spheres (pair 0), which would read the wrong tables."""
    n = radii.shape[0]
    base = manybody_size(n, L)
    if near.shape[0] != 0 and (int(near[0]) != L or int(near[1]) != n):
        scratch[3] = -1.0
        return 0
    red = near[int(near[3]) :] if near.shape[0] != 0 else near
    status = manybody_terms(rho, radii, P, V, L, A, g, scratch[:base], tol, red)
    if status >= 0:
        return status
    p = -1
    if near.shape[0] != 0:
        p = near_field_terms(rho, radii, P, V, near, A, g, scratch[base:])
    if p < 0 and not finite(A, g):  # spheres far inside each other: refused, not NaN
        scratch[2] = 0.0  # no warm start from it
        p = int(scratch[4])
    if p >= 0:
        scratch[3] = -1.0
    return p


def evaluate(rho: float, radii, P, V, L: int, tol: float = 1e-10, centres=None) -> tuple:
    """(A, g, sweeps) of :func:`corrected_terms` from a cold start, with tables at relative
    tolerance `tol` (Python API, tests, scripts; `centres`: :func:`pack`'s, for tables of the
    pairs in reach at P only); raises ValueError naming the pair if the kernel refuses the
    configuration (manybody.evaluate_with)."""
    scratch = np.zeros(int(scratch_size(len(radii), L)))
    near = pack(radii, L, tol, centres)
    return evaluate_with(corrected_terms, rho, radii, P, V, L, scratch, SOLVE_TOL, near)


def _ratio(a: float, b: float) -> float:
    """a / b for changes a, b >= 0: 0 when both vanish (spheres so far apart that A does not
    change in floating point), infinite when only b does."""
    if b > 0.0:
        return a / b
    return 0.0 if a == 0.0 else math.inf


def degree_for_tolerance(centres, radii, tol: float, L_max: int = 40, fold=None) -> int:
    """The smallest L at which the corrected A is estimated within tol x its largest entry of
    its limit, at the given configuration (the caller picks L once). With c_L the change from
    L - 1, c_L must be at most tol and the geometric tail of the changes to come at most
    tol / 2; the changes alternate in size between odd and even L, so the rate is taken over
    two degrees, q2 = max(c_L / c_(L-2), c_(L-1) / c_(L-3)), and the tail is
    (c_(L-1) + c_L) q2 / (1 - q2) (from L = 3, with q2 = (c_3 / c_2)^2). The tail matters near
    contact, where convergence slows: two spheres 0.02 R above a floor have q2 = 0.4 (rising,
    so the tail comes out 5 % low: hence tol / 2), and there the change alone chose a degree
    off by 1.6 x the tolerance. `fold` (3 N x 3 n), when given, measures A as
    fold^T A fold (the spheres' own A of an image system). Raises if L_max does not suffice."""
    P = np.asarray(centres, dtype=float).ravel()
    V = np.zeros_like(P)

    def inertia(L: int) -> np.ndarray:
        A = evaluate(1.0, radii, P, V, L, tol, centres=P)[0]
        return A if fold is None else fold.T @ A @ fold

    prev = inertia(1)
    c = [math.nan, math.nan]  # c[L]: the change from L - 1, relative to the largest entry
    for L in range(2, L_max + 1):
        cur = inertia(L)
        c.append(float(np.max(np.abs(cur - prev)) / np.max(np.abs(cur))))
        prev = cur
        if L < 3 or c[L] > tol:
            continue
        q2 = _ratio(c[L], c[L - 1]) ** 2 if L == 3 else _ratio(c[L], c[L - 2])
        if L >= 5:
            q2 = max(q2, _ratio(c[L - 1], c[L - 3]))
        if q2 < 1.0 and (c[L - 1] + c[L]) * q2 / (1.0 - q2) <= 0.5 * tol:
            return L
    raise RuntimeError(f"degree_for_tolerance: tol={tol} not reached by L={L_max}")
