"""An independent two-sphere added-mass solver in bispherical coordinates (no product code).

Written apart, as a check of ``hydro_plugin.exact`` (by a reviewing helper, 2026-12-25): the
product solves multipole series about each centre; this separates Laplace's equation in
bispherical coordinates, where the two spheres are coordinate surfaces.

    z = k sinh(xi) / w,  rho_cyl = k sin(eta) / w,  w = cosh(xi) - cos(eta);
    sphere 1: xi = +x1 (radius k / sinh x1), sphere 2: xi = -x2.

Phi = sqrt(w) sum_n f_n(xi) P_n^m(cos eta) cos(m phi), f_n = A_n e^{a (xi - x1)} +
B_n e^{-a (xi + x2)}, a = n + 1/2. The Neumann condition dPhi/dxi = U . dr/dxi on each sphere
(the metric factor cancels) couples neighbouring n (mu P_n^m = al_n P_{n+1}^m + be_n P_{n-1}^m):
a sparse system, solved with iterative refinement (near contact it is ill-conditioned). The
added mass is A_kl = -rho s_k Int_{S_k} Phi_l (e . e_xi) dS (s_1 = -1, s_2 = +1). Order m = 0
is motion along the line of centres, m = 1 across it. N doubles until the excess entries change
by less than `tol`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

SQ2 = np.sqrt(2.0)


def _geometry(R1: float, R2: float, d: float) -> tuple[float, float, float]:
    k = np.sqrt((d * d - (R1 + R2) ** 2) * (d * d - (R1 - R2) ** 2)) / (2 * d)
    return k, float(np.arcsinh(k / R1)), float(np.arcsinh(k / R2))


def _expansions(t: float, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Legendre coefficients (in P_n) of w^-1/2, w^-3/2, w^-5/2 at |xi| = t > 0."""
    a = n + 0.5
    e = np.exp(-a * t)
    st, ct = np.sinh(t), np.cosh(t)
    g1 = SQ2 * e
    g3 = 2 * SQ2 * a * e / st
    g5 = (2.0 / (3 * st)) * 2 * SQ2 * a * e * (a / st + ct / st**2)
    return g1, g3, g5


def _refined_solve(M: sp.csc_matrix, b: np.ndarray) -> np.ndarray:
    lu = spla.splu(M)
    x = lu.solve(b)
    for _ in range(2):
        x = x + lu.solve(b - M @ x)
    return x


def _order(m: int, R1: float, R2: float, d: float, N: int) -> np.ndarray:
    """The 2 x 2 added-mass block of order m (rho = 1, isolated parts included)."""
    k, x1, x2 = _geometry(R1, R2, d)
    n = np.arange(m, N + 1)
    nn = len(n)
    a = n + 0.5
    al = (n - m + 1) / (2 * n + 1.0)
    be = (n + m) / (2 * n + 1.0)
    rows, cols, vals = [], [], []
    rhs = np.zeros((2 * nn, 2))
    spheres = [(+x1, 0), (-x2, 1)]
    j = np.arange(nn)
    for xi, s in spheres:
        pA, pB = np.exp(a * (xi - x1)), np.exp(-a * (xi + x2))
        ch, sh = np.cosh(xi), np.sinh(xi)
        # coefficient of P_n: ch f_n' + sh/2 f_n - al_{n-1} f'_{n-1} - be_{n+1} f'_{n+1}
        r = s * nn + j
        rows += [r, r]
        cols += [j, nn + j]
        vals += [ch * a * pA + 0.5 * sh * pA, -ch * a * pB + 0.5 * sh * pB]
        jm = j[1:]
        c = -al[jm - 1]
        rows += [s * nn + jm] * 2
        cols += [jm - 1, nn + jm - 1]
        vals += [c * a[jm - 1] * pA[jm - 1], -c * a[jm - 1] * pB[jm - 1]]
        jp = j[:-1]
        c = -be[jp + 1]
        rows += [s * nn + jp] * 2
        cols += [jp + 1, nn + jp + 1]
        vals += [c * a[jp + 1] * pA[jp + 1], -c * a[jp + 1] * pB[jp + 1]]
        g1, g3, _ = _expansions(abs(xi), n)
        if m == 0:
            rhs[s * nn : (s + 1) * nn, s] = k * (-(sh**2) * g3 + ch * g1)
        else:  # sin(eta) w^-3/2 = 2 sqrt2 sum e^{-a t} P_n^1
            rhs[s * nn : (s + 1) * nn, s] = -k * sh * 2 * g1
    M = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(2 * nn, 2 * nn),
    )
    X = _refined_solve(M, rhs)
    A = np.zeros((2, 2))
    norm = 2.0 / (2 * n + 1) * (1.0 if m == 0 else n * (n + 1.0))
    for xi, s in spheres:
        pA, pB = np.exp(a * (xi - x1)), np.exp(-a * (xi + x2))
        ch, sh = np.cosh(xi), np.sinh(xi)
        _, g3, g5 = _expansions(abs(xi), n)
        if m == 0:
            G = 2 * np.pi * k**2 * (-(sh**2) * g5 + ch * g3)
        else:
            G = -np.pi * k**2 * sh * (2.0 / 3.0) * g3
        sign = -1.0 if s == 0 else 1.0
        for column in range(2):
            f = X[:nn, column] * pA + X[nn:, column] * pB
            A[s, column] = -sign * np.sum(f * G * norm)
    return A


def excess(R1: float, R2: float, d: float, tol: float = 1e-13) -> np.ndarray:
    """(alpha_1, alpha_2, C_x, beta_1, beta_2, C_y) for rho = 1 at centre distance d > R1 + R2:
    the self excesses over the isolated (2/3) pi R^3 along and across the line of centres and
    the couplings, hydro_plugin.exact.coaxial.PairExcess's convention."""
    _, x1, x2 = _geometry(R1, R2, d)
    iso = 2 * np.pi / 3 * np.array([R1**3, R2**3, 0.0, R1**3, R2**3, 0.0])
    N = int(40 / min(x1, x2, 40)) + 20
    previous = None
    while True:
        along, across = _order(0, R1, R2, d, N), _order(1, R1, R2, d, N)
        current = np.array([
            along[0, 0], along[1, 1], 0.5 * (along[0, 1] + along[1, 0]),
            across[0, 0], across[1, 1], 0.5 * (across[0, 1] + across[1, 0]),
        ]) - iso  # fmt: skip
        if previous is not None:
            change = np.max(np.abs(current - previous) / np.maximum(np.abs(current), 1e-300))
            if change < tol or N > 2_000_000:
                return current
        previous = current
        N *= 2
