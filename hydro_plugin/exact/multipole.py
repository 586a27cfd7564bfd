"""Added mass of N spheres of any radii in an unbounded ideal fluid, by multipoles (many-body).

The velocity potential is a sum of exterior solid harmonics about every centre,

    phi = sum_j sum_{n=1..L} sum_m x_jnm (R_j / r_j)^(n+1) Y_n^m(theta_j, varphi_j),

Y_n^m = sqrt((n-|m|)!/(n+|m|)!) P_n^|m|(cos theta) e^{i m varphi} (no Condon-Shortley phase).
The field of sphere j is re-expanded about centre i in regular harmonics r^n Y_n^m by the exact
multipole-to-local translation (Greengard & Rokhlin; the addition theorem for solid harmonics),
and the Neumann condition dphi/dn = U_i . n is imposed on every sphere, degree by degree
(the same equations as :mod:`hydro_plugin.exact.coaxial`, where the translation is coaxial):

    x_inm - (n/(n+1)) R_i^n sum_{j != i} sum_{n'm'} T^{ij}_{nm,n'm'} R_j^(n'+1) x_jn'm' = x0_inm,

x0 the isolated solution (degree 1 only). The potential is real, so x_{n,-m} = conj(x_nm) and the
system is written in the real unknowns (Re, Im of x_nm, m >= 0): (2n+1) per degree. With
x = x0 + delta and (I - M) delta = M x0, the kinetic energy T = 1/2 V.A V
(T = -(rho/2) sum_i oint phi U_i . n dS) gives A beyond the isolated added masses without
cancellation: A_kl - A0_kl = -4 pi rho R_l^2 sum_m delta^(k)_{l,1m} conj(g^(l)_m), with
g^(l) the degree-1 coefficients of e_l . n. A0 = diag((2/3) pi rho R^3) (Eq. 3, d -> infinity).

The degree L is chosen adaptively: from the a-priori rate of the closest pair
(:func:`hydro_plugin.exact.coaxial.limit_ratio`) and then grown until two successive degrees
agree to ``tol`` relative to the largest entry of A. Near contact L grows like 1/sqrt(gap);
two spheres at any gap are better served by :mod:`hydro_plugin.exact.coaxial`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
from scipy.special import gammaln

from hydro_plugin.exact.blas_threads import single_blas_thread
from hydro_plugin.exact.coaxial import limit_ratio
from hydro_plugin.exact.spheres import checked_spheres

#: Largest degree the adaptive solver will try (the system has N L (L + 2) real unknowns).
L_MAX = 60


def legendre_table(lmax: int, x: float, s: float | None = None) -> np.ndarray:
    """P[l, m] = sqrt((l-m)!/(l+m)!) P_l^m(x) for 0 <= m <= l <= lmax (no Condon-Shortley
    phase), by the stable three-term recurrence in l. s = sqrt(1 - x^2), best given from the
    direction's components (near the axis 1 - x^2 cancels: at an angle of 1e-9 it is 0)."""
    P = np.zeros((lmax + 1, lmax + 1))
    if s is None:
        s = math.sqrt(max(0.0, 1.0 - x * x))
    P[0, 0] = 1.0
    for m in range(1, lmax + 1):
        P[m, m] = P[m - 1, m - 1] * s * math.sqrt((2 * m - 1) / (2 * m))
    for m in range(lmax):
        P[m + 1, m] = x * math.sqrt(2 * m + 1) * P[m, m]
    for m in range(lmax + 1):
        for deg in range(m + 2, lmax + 1):
            back = math.sqrt((deg - 1) ** 2 - m * m) * P[deg - 2, m]
            P[deg, m] = ((2 * deg - 1) * x * P[deg - 1, m] - back) / math.sqrt(deg * deg - m * m)
    return P


@lru_cache(maxsize=4)  # the grids are (L(L+2))^2 entries each: keep few degrees
def _layout(L: int):
    """Real unknowns of one sphere: degree n, order m >= 0, part (0: Re, 1: Im), in order
    [Re x_n0, Re x_n1, Im x_n1, ..., Re x_nn, Im x_nn] for n = 1..L (offset n^2 - 1)."""
    n, m, part = [], [], []
    for deg in range(1, L + 1):
        n.append(deg), m.append(0), part.append(0)
        for order in range(1, deg + 1):
            n += [deg, deg]
            m += [order, order]
            part += [0, 1]
    n, m, part = (np.array(a) for a in (n, m, part))
    # the complex coefficients T(n, k; n', +-m') needed, as broadcast index grids
    nt, kt = n[:, None].astype(float), m[:, None].astype(float)
    ns, ms = n[None, :].astype(float), m[None, :].astype(float)
    N = (nt + ns).astype(int)
    grids = {}
    for sgn in (1, -1):
        Mq = (sgn * ms - kt).astype(int)
        absM = np.abs(Mq)
        log_mag = 0.5 * (
            gammaln(N - absM + 1.0)
            + gammaln(N + absM + 1.0)
            - gammaln(ns - ms + 1.0)
            - gammaln(ns + ms + 1.0)
            - gammaln(nt - kt + 1.0)
            - gammaln(nt + kt + 1.0)
        )
        power = (np.abs(kt - sgn * ms) - kt - ms).astype(int) % 4  # i^power, exactly
        phase = np.array([1.0, 1j, -1.0, -1j])[power] * (-1.0) ** ns
        grids[sgn] = (Mq, log_mag, phase)
    return n, m, part, N, grids


def _irregular_table(lmax: int, Q: np.ndarray) -> np.ndarray:
    """Y[N, M + lmax] = Y_N^M(alpha, beta) / rho^(N+1) at Q = (rho, alpha, beta), |M| <= N <= lmax
    (zero elsewhere): the irregular solid harmonics the translation is built from."""
    rho = float(np.linalg.norm(Q))
    P = legendre_table(lmax, Q[2] / rho, math.hypot(Q[0], Q[1]) / rho)
    beta = math.atan2(Q[1], Q[0])
    N = np.arange(lmax + 1)[:, None]
    M = np.arange(-lmax, lmax + 1)[None, :]
    absM = np.abs(M)
    ok = absM <= N
    vals = P[N, np.minimum(absM, N)] * np.exp(1j * M * beta) / rho ** (N + 1.0)
    return np.where(ok, vals, 0.0)


def _irregular_gradient(Y: np.ndarray) -> tuple:
    """d/dQ_x, d/dQ_y, d/dQ_z of the table Y (one degree less), by the ladder relations
    d_z Y_N^M = -sqrt((N+1)^2 - M^2) Y_{N+1}^M and (d_x +- i d_y) Y_N^M =
    -+ sgn sqrt((N +- M + 1)(N +- M + 2)) Y_{N+1}^{M+-1} (sgn = +1 for +-M >= 0, else -1)."""
    lmax = Y.shape[0] - 2
    off = Y.shape[0] - 1
    N = np.arange(lmax + 1)[:, None].astype(float)
    M = np.arange(-lmax, lmax + 1)[None, :]
    up = Y[1:, :]  # Y_{N+1}^{...}, rows N = 0..lmax
    cols = M[0] + off
    y_same, y_plus, y_minus = up[:, cols], up[:, cols + 1], up[:, cols - 1]
    dz = -np.sqrt(np.maximum((N + 1) ** 2 - M**2, 0.0)) * y_same
    sp = np.where(M >= 0, -1.0, 1.0) * np.sqrt(np.maximum((N + M + 1) * (N + M + 2), 0.0))
    sm = np.where(M > 0, 1.0, -1.0) * np.sqrt(np.maximum((N - M + 1) * (N - M + 2), 0.0))
    d_plus, d_minus = sp * y_plus, sm * y_minus
    ok = np.abs(M) <= N
    return tuple(np.where(ok, g, 0.0) for g in (0.5 * (d_plus + d_minus),
                                                 (d_plus - d_minus) / 2j, dz))  # fmt: skip


def _real_block(L: int, R_i: float, R_j: float, Y: np.ndarray) -> np.ndarray:
    """The real block M^{ij} built from a table Y of irregular harmonics (or of a derivative)."""
    n, m, part, N, grids = _layout(L)
    off = (Y.shape[1] - 1) // 2
    nt = n[:, None].astype(float)
    ns = n[None, :].astype(float)
    radial = nt * math.log(R_i) + (ns + 1.0) * math.log(R_j)
    T = {}
    for sgn, (Mq, log_mag, phase) in grids.items():
        T[sgn] = phase * np.exp(log_mag + radial) * Y[N, Mq + off]
    Tp, Tm = T[1], T[-1]
    tgt_im = (part == 1)[:, None]
    src_im = (part == 1)[None, :]
    Tm = np.where((m == 0)[None, :], 0.0, Tm)  # m' = 0 is one complex coefficient, counted once
    out = np.where(
        tgt_im,
        np.where(src_im, (Tp - Tm).real, (Tp + Tm).imag),
        np.where(src_im, -(Tp - Tm).imag, (Tp + Tm).real),
    )
    return (nt / (nt + 1.0)) * out


def _pair_block(L: int, R_i: float, R_j: float, Q: np.ndarray) -> np.ndarray:
    """The real block M^{ij} (target sphere i, source sphere j at Q = c_j - c_i from it)."""
    return _real_block(L, R_i, R_j, _irregular_table(2 * L, Q))


def _unit_rhs(R: float) -> np.ndarray:
    """x0 (first three real unknowns: Re x_10, Re x_11, Im x_11) for unit U along x, y, z.

    e . n = U_z Y_1^0 + 2 Re(g_1 Y_1^1) with g_1 = (U_x - i U_y)/sqrt 2; x0 = -R g / 2."""
    g = np.array([[0.0, 1 / math.sqrt(2), 0.0], [0.0, 0.0, -1 / math.sqrt(2)], [1.0, 0.0, 0.0]])
    return -0.5 * R * g, g  # rows: direction x, y, z


@dataclass(frozen=True)
class MultipoleSolution:
    """A (3N x 3N, rho included, isolated added masses included), the degree L used, and the
    change of A from the previous degree relative to its largest entry (error estimate)."""

    A: np.ndarray
    L: int
    error: float


def _scaled(centres, radii) -> tuple:
    """Checked centres and radii in units of the largest radius ell (so that R^n and
    rho^-(n+1) neither overflow nor underflow where it matters), and ell."""
    centres, radii = checked_spheres(centres, radii, touching=False)
    ell = float(np.max(radii))
    return centres / ell, radii / ell, ell


def _system(centres: np.ndarray, radii: np.ndarray, L: int):
    """S = I - M (N K x N K), X0 (the isolated solutions, N K x 3N) and B (N K x 3N, the
    energy functional: A - A0 = (S^-1 X0 - X0)^T B for rho = 1)."""
    N = len(radii)
    K = L * (L + 2)
    S = np.eye(N * K)
    for i in range(N):
        for j in range(N):
            if i != j:
                Q = centres[j] - centres[i]
                S[i * K : (i + 1) * K, j * K : (j + 1) * K] = -_pair_block(L, radii[i], radii[j], Q)
    X0 = np.zeros((N * K, 3 * N))
    B = np.zeros((N * K, 3 * N))
    weights = np.array([1.0, 2.0, 2.0])  # conj(g) summed over m = -1, 0, 1, in real parts
    for s in range(N):
        x0, g = _unit_rhs(radii[s])
        X0[s * K : s * K + 3, 3 * s : 3 * s + 3] = x0.T
        B[s * K : s * K + 3, 3 * s : 3 * s + 3] = (
            -4.0 * math.pi * radii[s] ** 2 * (weights[:, None] * g.T)
        )
    return S, X0, B


def _isolated(radii: np.ndarray) -> np.ndarray:
    return np.diag(np.repeat((2.0 / 3.0) * math.pi * radii**3, 3))


@single_blas_thread()
def added_mass_at(centres, radii, L: int, rho: float = 1.0, symmetrize: bool = True):
    """A (3N x 3N) at fixed degree L: isolated parts plus the many-body excess.

    symmetrize=False returns the excess as computed, whose asymmetry measures the truncation
    (the exact A is symmetric: it is the Hessian of T in V)."""
    centres, radii, ell = _scaled(centres, radii)
    S, X0, B = _system(centres, radii, L)
    E = (np.linalg.solve(S, X0) - X0).T @ B
    if symmetrize:
        E = 0.5 * (E + E.T)
    return rho * ell**3 * (_isolated(radii) + E)


@single_blas_thread()
def added_mass_gradient(centres, radii, L: int, rho: float = 1.0) -> tuple:
    """A and dA/dP at fixed degree L: dA[p] = dA/dP_p (3N, 3N, 3N), P = centres.ravel().

    The exact derivative of the truncated system (so finite differences of
    :func:`added_mass_at` at the same L agree with it to their own error): with X = S^-1 X0 and
    the adjoint W = S^-T B, dA_kl = W_l . dM X_k, and dM^{ij}/dQ (Q = c_j - c_i) comes from the
    ladder relations of the irregular harmonics (:func:`_irregular_gradient`). This is what a
    force consistent with the energy, -dT/dP = -1/2 V.(dA/dP) V, needs for N >= 3.
    """
    centres, radii, ell = _scaled(centres, radii)
    N = len(radii)
    K = L * (L + 2)
    S, X0, B = _system(centres, radii, L)
    lu = scipy.linalg.lu_factor(S)
    X = scipy.linalg.lu_solve(lu, X0)
    W = scipy.linalg.lu_solve(lu, B, trans=1)
    E = (X - X0).T @ B
    dA = np.zeros((3 * N, 3 * N, 3 * N))
    for i in range(N):
        for j in range(N):
            if i == j:
                continue
            grads = _irregular_gradient(_irregular_table(2 * L + 1, centres[j] - centres[i]))
            Wi = W[i * K : (i + 1) * K]
            Xj = X[j * K : (j + 1) * K]
            for c in range(3):
                dM = _real_block(L, radii[i], radii[j], grads[c])
                G = (dM @ Xj).T @ Wi
                G = 0.5 * (G + G.T)
                dA[3 * j + c] += G  # Q = c_j - c_i
                dA[3 * i + c] -= G
    return rho * ell**3 * (_isolated(radii) + 0.5 * (E + E.T)), rho * ell**2 * dA


def initial_degree(centres, radii, tol: float) -> int:
    """The a-priori degree: lam^(2L) ~ tol / 10 for the pair with the slowest rate lam (the
    energy converges like lam^(2L): the potential error squared, A being variational)."""
    centres = np.asarray(centres, dtype=float)
    lam = 0.0
    for i in range(len(radii)):
        for j in range(i + 1, len(radii)):
            d = float(np.linalg.norm(centres[j] - centres[i]))
            lam = max(lam, limit_ratio(float(radii[i]), float(radii[j]), d))
    if lam <= 0.0:
        return 2
    return max(2, int(math.ceil(0.5 * math.log(tol / 10.0) / math.log(lam))))


@single_blas_thread()
def added_mass(centres, radii, rho: float = 1.0, tol: float = 1e-8) -> MultipoleSolution:
    """The converged A of N spheres (centres (N, 3), radii (N,)): T = 1/2 V.A V.

    Grows L from :func:`initial_degree` by about a sixth (at least 1) until two successive
    degrees agree to ``tol`` times the largest entry of A; raises if L would pass L_MAX.
    """
    _scaled(centres, radii)  # checks the input before any work
    L = min(initial_degree(centres, radii, tol), L_MAX)
    prev = added_mass_at(centres, radii, L, rho)
    while True:
        if L >= L_MAX:
            raise RuntimeError(
                f"added_mass: tolerance {tol} not reached by L={L_MAX}; the spheres are too "
                "close for the N-sphere solver (use hydro_plugin.exact.coaxial for a pair)"
            )
        L_next = min(L_MAX, L + max(1, L // 6))
        cur = added_mass_at(centres, radii, L_next, rho)
        err = float(np.max(np.abs(cur - prev)) / np.max(np.abs(cur)))
        L = L_next
        if err <= tol:
            return MultipoleSolution(A=cur, L=L, error=err)
        prev = cur
