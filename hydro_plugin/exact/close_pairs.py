"""N spheres down to contact: each close pair's high degrees reduced exactly (numpy reference).

At a degree L the many-body solve (:mod:`hydro_plugin.exact.multipole`) misses, for a close
pair, the flow in its gap, which needs degrees of order 1/sqrt(gap) on both spheres (at contact
the squeeze motion converges only algebraically). Adding the pair's converged coefficients less
the pair alone at degree L (:mod:`hydro_plugin.exact.near_field`, the plugin's method) fixes the
pair's response to its own motion, but not its response to the other spheres' flow. This module
fixes both, for the pairs it is given:

- In the pair's frame (e from i to j along z) the pair's own equations keep the azimuthal order
  m. Give both spheres the degrees L < n <= L_hi as well, for every m <= L; the far spheres do
  not see those (their fields there are O((R/D)^n), the same order as the degree-L truncation
  of the far interactions). The high unknowns then solve the pair's equations alone,
  x_h = (I - M_hh)^-1 M_hl x_l, and eliminating them adds to the pair's degree-L blocks

      C_m = M_lh (I - M_hh)^-1 M_hl       (a Schur complement, per m, Re and Im parts alike),

  so that the degree-L system becomes (I - M - C) x = x0: the pair answers any flow of degree
  <= L, the others' included, as the pair at degree L_hi does. C has diagonal blocks (sphere i
  to i through j's high degrees).
- The pair frame is reached by rotating the harmonics: x' = D x, D block-diagonal per degree,
  found here from the harmonics' values at sample directions (a reference, not a fast path);
  the pair's blocks in the global frame gain D^-1 C D.
- The pair alone is then its truncation at L_hi; the converged two-sphere coefficients less
  that truncation are added, as near_field adds them at L (:func:`near_field.pair_matrix`).
  For two spheres the result is the converged pair exactly; at contact the converged values are
  the L-extrapolated ones (:func:`hydro_plugin.exact.coaxial.contact_excess`).

What is left is the degree-L truncation of the interactions with the far spheres (geometric in
L, as for separated spheres) and the pair's high degrees beyond L_hi in its response to them.

Each sphere may be in one reduced pair at most (refused otherwise, unless shared=True): a
sphere between two close neighbours has one set of high degrees, which the two pairs would each
solve for on their own. Measured (docs/exact.md, against :mod:`hydro_plugin.exact.chain` for
chains): what that misses is the shared sphere's high-degree response to one neighbour as the
other neighbour feels it, in its low degrees (73 to 96 % of the error at gaps) and in its own
high degrees; the error then falls with L only as fast as without any reduction (like lam^(2L)
at a gap, like L^-2 at contact: three touching spheres on a line 1.6e-3 at L = 12, 1.5e-4 at
L = 40), so chains and clusters of contacts are outside this reference. Used to measure the
plugin's solve at contact (scripts/near_contact.py), where the multipole solve itself does not
converge.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.exact import coaxial, multipole
from hydro_plugin.exact.blas_threads import single_blas_thread
from hydro_plugin.exact.near_field import pair_matrix
from hydro_plugin.exact.spheres import checked_spheres


def _harmonic_values(L: int, U: np.ndarray) -> np.ndarray:
    """The real basis of the layout at unit directions U (S x 3): row s, column a is the angular
    part of the unknown a (Re x_n0 -> Y_n^0, Re x_nm -> 2 Re Y_n^m, Im x_nm -> -2 Im Y_n^m, so
    that sum_a x_a phi_a = sum_m x_nm Y_n^m with x_{n,-m} = conj(x_nm))."""
    n_all, m_all, part, *_ = multipole._layout(L)
    out = np.empty((len(U), len(n_all)))
    for s, u in enumerate(U):
        P = multipole.legendre_table(L, float(u[2]), math.hypot(u[0], u[1]))
        phi = math.atan2(u[1], u[0])
        for a, (n, m, p) in enumerate(zip(n_all, m_all, part, strict=True)):
            if m == 0:
                out[s, a] = P[n, 0]
            elif p == 0:
                out[s, a] = 2.0 * P[n, m] * math.cos(m * phi)
            else:
                out[s, a] = -2.0 * P[n, m] * math.sin(m * phi)
    return out


def _to_pair_frame(e: np.ndarray) -> np.ndarray:
    """A rotation matrix R with R e = z (the smallest rotation; a half turn about x if e = -z)."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(e, z)
    c = float(e @ z)
    if np.linalg.norm(v) < 1e-14:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def harmonic_rotation(L: int, R: np.ndarray) -> np.ndarray:
    """D (K x K, K = L (L + 2)): the unknowns of a potential in coordinates r' = R r are D x.

    f(r) = sum x_a phi_a(r) = sum x'_a phi_a(R r), so Phi(U) D = Phi(R^T U) at any directions U;
    solved per degree by least squares on 4L + 4 directions (a Fibonacci sphere)."""
    S = 4 * L + 4
    k = np.arange(S) + 0.5
    z = 1.0 - 2.0 * k / S
    az = math.pi * (1.0 + math.sqrt(5.0)) * k
    U = np.column_stack([np.sqrt(1 - z * z) * np.cos(az), np.sqrt(1 - z * z) * np.sin(az), z])
    here, there = _harmonic_values(L, U), _harmonic_values(L, U @ R)
    K = L * (L + 2)
    D = np.zeros((K, K))
    for n in range(1, L + 1):
        block = slice(n * n - 1, (n + 1) * (n + 1) - 1)
        D[block, block] = np.linalg.lstsq(here[:, block], there[:, block], rcond=None)[0]
    return D


def pair_reduction(m: int, L: int, L_hi: int, R_i: float, R_j: float, d: float) -> np.ndarray:
    """C_m of the module docstring: (2 k x 2 k, k = L - max(1, m) + 1; rows and columns sphere
    i's degrees max(1, m)..L, then j's), sphere j at d z from sphere i."""
    n0 = max(1, m)
    k = L - n0 + 1
    A = coaxial._translation(m, L_hi, R_i, R_j, d)  # on i from j: rows i's degrees
    B = coaxial._translation(m, L_hi, R_j, R_i, -d)  # on j from i
    # M couples the spheres only: the high unknowns (x_i, x_j) solve x_i = A_hh x_j + A_hl y_j,
    # x_j = B_hh x_i + B_hl y_i for the low ones y; eliminate x_j (one solve of half the size)
    A_hh, B_hh = A[k:, k:], B[k:, k:]
    S = np.eye(A_hh.shape[0]) - A_hh @ B_hh
    x_i = np.linalg.solve(S, np.hstack([A_hh @ B[k:, :k], A[k:, :k]]))  # columns: y_i, y_j
    x_j = B_hh @ x_i
    x_j[:, :k] += B[k:, :k]
    return np.vstack([A[:k, k:] @ x_j, B[:k, k:] @ x_i])  # rows: i's low degrees, then j's


def _pair_correction(L: int, L_hi: int, R_i: float, R_j: float, d: float) -> np.ndarray:
    """The 2K x 2K correction C in the pair frame, in the layout's unknowns (i's, then j's)."""
    n_all, m_all, part, *_ = multipole._layout(L)
    K = len(n_all)
    C = np.zeros((2 * K, 2 * K))
    for m in range(L + 1):
        Cm = pair_reduction(m, L, L_hi, R_i, R_j, d)
        k = Cm.shape[0] // 2
        for p in (0, 1) if m > 0 else (0,):
            rows = np.flatnonzero((m_all == m) & (part == p))  # degrees max(1, m)..L, in order
            idx = np.r_[rows, K + rows]
            C[np.ix_(idx, idx)] += Cm
            assert len(rows) == k
    return C


@single_blas_thread()
def reduced_added_mass(centres, radii, L: int, L_hi: int, pairs, rho: float = 1.0,
                       shared: bool = False) -> np.ndarray:  # fmt: skip
    """A (3N x 3N) of N spheres (touching allowed, overlap not) at degree L, with each pair
    (i, j) of `pairs` (disjoint: a sphere in one at most) reduced at degree L_hi and its
    converged coefficients added (module docstring); rho included, isolated added masses
    included. shared=True lets a sphere be in several pairs, each reduced on its own, as the
    compiled kernel reduces every pair (kernel.reduction): a check of that algebra, not a
    converged reference (see the module docstring)."""
    centres, radii = checked_spheres(centres, radii, touching=True)
    if not 1 <= L < L_hi:
        raise ValueError(f"degrees must satisfy 1 <= L < L_hi, got L = {L}, L_hi = {L_hi}")
    ell = float(np.max(radii))
    P, Rs = centres / ell, radii / ell
    n = len(Rs)
    for pair in pairs:
        if len(pair) != 2 or pair[0] == pair[1] or not all(0 <= s < n for s in pair):
            raise ValueError(f"pair {tuple(pair)}: two different sphere indices below {n} needed")
    seen: dict[int, tuple] = {}
    for pair in pairs if not shared else ():
        for s in pair:
            if s in seen:
                raise ValueError(
                    f"sphere {s} is in reduced pairs {seen[s]} and {tuple(pair)}: each sphere may "
                    "be in one at most (module docstring)"
                )
            seen[s] = tuple(pair)
    S, X0, B = multipole._system(P, Rs, L)
    K = L * (L + 2)
    excess = np.zeros((3 * n, 3 * n))
    for i, j in pairs:
        Q = P[j] - P[i]
        d = float(np.linalg.norm(Q))
        D = harmonic_rotation(L, _to_pair_frame(Q / d))
        C = _pair_correction(L, L_hi, float(Rs[i]), float(Rs[j]), d)
        Dinv = np.linalg.inv(D)
        for a, s in enumerate((i, j)):
            for b, t in enumerate((i, j)):
                block = Dinv @ C[a * K : (a + 1) * K, b * K : (b + 1) * K] @ D
                S[s * K : (s + 1) * K, t * K : (t + 1) * K] -= block
        if d <= (Rs[i] + Rs[j]) * (1.0 + 1e-12):
            converged = coaxial.converged_contact_excess(float(Rs[i]), float(Rs[j])).values()
        else:
            converged = coaxial.pair_excess(float(Rs[i]), float(Rs[j]), d, tol=1e-12).values()
        truncated = coaxial.excess_at(L_hi, float(Rs[i]), float(Rs[j]), d)
        idx = np.r_[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
        excess[np.ix_(idx, idx)] += pair_matrix(converged - truncated, Q / d)
    E = (np.linalg.solve(S, X0) - X0).T @ B
    E = 0.5 * (E + E.T)
    return rho * ell**3 * (multipole._isolated(Rs) + E + excess)
