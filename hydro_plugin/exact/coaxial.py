"""Two spheres in an unbounded ideal fluid, solved exactly in the frame of their line of centres.

Why a separate two-sphere solver: for a pair, the line of centres is an axis of symmetry, so the
multipole problem splits by azimuthal order m (translation along the axis keeps m) and only
m = 0 (motion along the line of centres, Eq. 3 of the paper) and m = 1 (across it, Eq. 9) are
driven. Each is a real system of size 2L, cheap enough to reach contact (L in the thousands);
:mod:`hydro_plugin.exact.multipole` solves the general N-sphere problem and is checked against it.

Method (Lamb, Hydrodynamics, Sec. 98, carried to all orders). Sphere 1 (radius R_1) at the origin,
sphere 2 (R_2) at +d on the z axis, e = z. The potential is phi = phi_1 + phi_2 with

    phi_j = sum_{n=1..L} x_jn (R_j / r_j)^(n+1) Pbar_n^m(cos theta_j) cos(m varphi),

Pbar_n^m = sqrt((n-m)!/(n+m)!) P_n^m (no Condon-Shortley phase). Re-expanded about the other
centre (exact coaxial translation, derived from 1/|r - c z| = sum r^k P_k / c^(k+1)),

    Pbar_n^m e^{im..}/r'^(n+1) = sum_k (-1)^(n+m) (n+k)! / sqrt((n-m)!(n+m)!(k-m)!(k+m)!)
                                 sgn(c)^(n+k) |c|^-(n+k+1) r^k Pbar_k^m e^{im..},

(r' measured from the centre at c z). The Neumann condition dphi/dr_i = U_i . n on r_i = R_i,
degree by degree, reads x_in - (n/(n+1)) R_i^n sum_n' T_nn' R_j^(n'+1) x_jn' = x0_in, with x0 the
isolated solution x0_i1 = -R_i/2 per unit speed. Writing x = x0 + delta, (I - M) delta = M x0,
and the kinetic energy T = -(rho/2) sum_i oint phi U_i . n dS gives the excess over the isolated
added masses without cancellation:

    A_kl - delta_kl (2/3) pi rho R_k^3 = -4 pi rho R_l^2 delta^(k)_{l,1}     (m = 0 and m = 1).

Convergence: geometric in L, the energy like lam^(2L), lam = max_i xi_i / R_i and
xi_i the distance of the pair's limit point (the accumulation point of Hicks' image system) from
centre i. At contact lam = 1 and the motions that squeeze the gap converge algebraically;
:func:`contact_excess` extrapolates in L with the error model sum c_p L^-p (log L), p = 2, 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numba.extending import register_jitable
from scipy.special import gammaln

from hydro_plugin import user_warning
from hydro_plugin.exact.blas_threads import single_blas_thread

#: Largest degree the adaptive solver will use away from contact (a 2L x 2L dense solve).
L_MAX = 3000


@lru_cache(maxsize=8)
def _translation_base(m: int, L: int):
    """The parts of :func:`_translation` that depend on the degrees only (cached per m, L)."""
    n0 = max(1, m)
    n = np.arange(n0, L + 1, dtype=float)[:, None]  # degree on sphere i (regular part)
    k = np.arange(n0, L + 1, dtype=float)[None, :]  # degree of the source on sphere j
    log_fact = gammaln(n + k + 1.0) - 0.5 * (
        gammaln(k - m + 1) + gammaln(k + m + 1) + gammaln(n - m + 1) + gammaln(n + m + 1)
    )
    sign = (-1.0) ** (k + m) * (n / (n + 1.0))
    parity = (-1.0) ** (n + k)
    return n, k, log_fact, sign, parity


#: Largest L of the direct form of :func:`_translation` (its factorial ratios, below
#: e^(2 L log 2), stay finite in float64 up to about L = 510).
DIRECT_L = 128


@lru_cache(maxsize=64)
def _direct_base(m: int, L: int):
    """(n, k, sign exp(log_fact), parity) of :func:`_translation_base`, L <= DIRECT_L (64 of
    these, a few hundred kB each: a table's sweep over m and both orders of a pair stay)."""
    n, k, log_fact, sign, parity = _translation_base(m, L)
    return n, k, sign * np.exp(log_fact), parity


def _translation(m: int, L: int, R_i: float, R_j: float, c: float) -> np.ndarray:
    """M_nn' (n, n' = max(1, m)..L) of the condition on sphere i from sphere j at c z from it.

    Up to DIRECT_L as the factorial ratio times the powers (R_i/|c|)^n (R_j/|c|)^(n'+1) (both
    below 1 for spheres that do not overlap, so nothing overflows; an entry that underflows is
    below 1e-300 of the factorial ratio); beyond, through logarithms."""
    if L <= DIRECT_L:
        n, k, ratio, parity = _direct_base(m, L)
        a = abs(c)
        out = ratio * (R_i / a) ** n * (R_j / a) ** (k + 1.0)
        return out if c > 0 else out * parity
    n, k, log_fact, sign, parity = _translation_base(m, L)
    log_mag = (
        log_fact
        + (n * math.log(R_i) + (k + 1.0) * math.log(R_j))
        - ((n + k + 1.0) * math.log(abs(c)))
    )
    out = sign * np.exp(log_mag)
    return out if c > 0 else out * parity


def excess_matrix(m: int, L: int, R_1: float, R_2: float, d: float) -> np.ndarray:
    """The 2 x 2 excess of A over the isolated added masses for mode m at degree L, rho = 1.

    m = 0: velocities along e (entries: [[alpha_1, C_x], [C_x, alpha_2]], C_x = e.C.e);
    m = 1: velocities across e ([[beta_1, C_y], [C_y, beta_2]]). Not symmetrised: the
    asymmetry is a check on the truncation (it vanishes as L grows).
    """
    if m not in (0, 1):
        raise ValueError(f"mode m must be 0 or 1, got {m}")
    K = L - max(1, m) + 1
    S = np.eye(2 * K)
    M12 = _translation(m, L, R_1, R_2, d)
    M21 = _translation(m, L, R_2, R_1, -d)
    S[:K, K:] = -M12
    S[K:, :K] = -M21
    rhs = np.zeros((2 * K, 2))
    rhs[:K, 1] = M12[:, 0] * (-0.5 * R_2)  # sphere 2 moving: M x0 seen on sphere 1
    rhs[K:, 0] = M21[:, 0] * (-0.5 * R_1)  # sphere 1 moving: seen on sphere 2
    delta = np.linalg.solve(S, rhs)
    R = (R_1, R_2)
    out = np.empty((2, 2))
    for k in range(2):
        for s in range(2):
            out[k, s] = -4.0 * math.pi * R[s] ** 2 * delta[s * K, k]
    return out


@register_jitable
def limit_ratio(R_1: float, R_2: float, d: float) -> float:
    """lam = max(xi_1 / R_1, xi_2 / R_2) < 1: the geometric convergence ratio per degree.

    xi_i is the distance from centre i of the limit point inside sphere i of the coaxal system
    the two spheres belong to (where the images of each in the other accumulate); the exterior
    expansion of sphere i converges down to r_i = xi_i, so its degree-n terms fall like
    (xi_i/R_i)^n on the surface, and the energy's error like lam^(2L). Plain floats
    (``register_jitable``): the engine plugin's proximity check compiles it as it stands.
    """
    if d <= R_1 + R_2:
        return 1.0
    root = math.sqrt((d * d - (R_1 + R_2) ** 2) * (d * d - (R_1 - R_2) ** 2))
    xi_1 = (d * d + R_1 * R_1 - R_2 * R_2 - root) / (2.0 * d)
    xi_2 = (d * d + R_2 * R_2 - R_1 * R_1 - root) / (2.0 * d)
    return max(xi_1 / R_1, xi_2 / R_2, 0.0)


@dataclass(frozen=True)
class PairExcess:
    """Excess inertia of a pair over the isolated added masses, in the line-of-centres frame.

    alpha_i, beta_i: self excess of sphere i along / across e; C_x = e.C.e (along, negative),
    C_y (across, positive). L: the degree used; error: the change from the previous degree
    (an estimate of the truncation error of every entry).
    """

    alpha_1: float
    alpha_2: float
    C_x: float
    beta_1: float
    beta_2: float
    C_y: float
    L: int
    error: float

    def values(self) -> np.ndarray:
        """(alpha_1, alpha_2, C_x, beta_1, beta_2, C_y) as an array."""
        return np.array([self.alpha_1, self.alpha_2, self.C_x, self.beta_1, self.beta_2, self.C_y])


def excess_at(L: int, R_1: float, R_2: float, d: float) -> np.ndarray:
    """(alpha_1, alpha_2, C_x, beta_1, beta_2, C_y) at the fixed degree L (rho = 1), any d > 0:
    the truncated system is evaluated as it is, at contact too (the converged values need
    :func:`pair_excess` or :func:`contact_excess`)."""
    ax = excess_matrix(0, L, R_1, R_2, d)
    tr = excess_matrix(1, L, R_1, R_2, d)
    c_x = 0.5 * (ax[0, 1] + ax[1, 0])
    c_y = 0.5 * (tr[0, 1] + tr[1, 0])
    return np.array([ax[0, 0], ax[1, 1], c_x, tr[0, 0], tr[1, 1], c_y])


def _scales(R_1: float, R_2: float, d: float) -> np.ndarray:
    """Lamb's leading far-field sizes of the six excess entries (rho = 1), for relative errors."""
    p = R_1**3 * R_2**3
    return np.array(
        [
            2 * math.pi * R_1**3 * p / d**6,
            2 * math.pi * R_2**3 * p / d**6,
            2 * math.pi * p / d**3,
            0.5 * math.pi * R_1**3 * p / d**6,
            0.5 * math.pi * R_2**3 * p / d**6,
            math.pi * p / d**3,
        ]
    )


@single_blas_thread()
def pair_excess(
    R_1: float, R_2: float, d: float, rho: float = 1.0, tol: float = 1e-10
) -> PairExcess:
    """The converged excess inertia of two spheres at centre distance d > R_1 + R_2.

    L starts from the a-priori estimate lam^(2L) ~ tol/10 (the energy is variational: its
    error is the square of the potential's, ~ lam^L) and grows by a quarter until two
    successive degrees agree to tol relative to each entry's far-field size (Lamb's leading
    terms, which bound the entries from below up to a factor of order one).
    """
    if not (R_1 > 0 and R_2 > 0):
        raise ValueError(f"radii must be positive, got R_1={R_1}, R_2={R_2}")
    if not d > R_1 + R_2:
        raise ValueError(
            f"pair_excess needs separated spheres: d={d} <= R_1 + R_2={R_1 + R_2}; "
            "use contact_excess at contact"
        )
    lam = limit_ratio(R_1, R_2, d)
    L = max(4, int(math.ceil(0.5 * math.log(tol / 10.0) / math.log(lam))) + 2) if lam > 0 else 4
    L = min(L, L_MAX)
    scale = _scales(R_1, R_2, d)
    prev = excess_at(L, R_1, R_2, d)
    while True:
        L_next = min(L_MAX, L + max(2, L // 4))
        cur = excess_at(L_next, R_1, R_2, d)
        err = float(np.max(np.abs(cur - prev) / scale))
        L = L_next
        if err <= tol:
            break
        if L >= L_MAX:
            raise RuntimeError(
                f"pair_excess: tolerance {tol} not reached at L={L_MAX} for R_1={R_1}, "
                f"R_2={R_2}, d={d} (estimated relative error {err:.2e}); use a looser tol"
            )
        prev = cur
    v = rho * cur
    return PairExcess(*(float(x) for x in v), L=L, error=err)


def _extrapolation_basis(L: np.ndarray) -> np.ndarray:
    """c_0 + sum_{p=2,3} (a_p log^2 L + b_p log L + c_p) L^-p, less c_3's log^2 (7 terms)."""
    lg = np.log(L)
    return np.column_stack(
        [np.ones_like(L), lg**2 / L**2, lg / L**2, 1 / L**2, lg**2 / L**3, lg / L**3, 1 / L**3]
    )


def extrapolate(Ls, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(value, value_lo): the constant of the fit of :func:`_extrapolation_basis` to `vals`
    (one row per degree of `Ls`, any trailing shape), with every degree and without the two
    highest (their difference is the error estimate of contact_excess, exact.chain and
    exact.cluster)."""
    vals = np.asarray(vals)
    flat = vals.reshape(len(vals), -1)
    B = _extrapolation_basis(np.asarray(Ls, dtype=float))
    hi = np.linalg.lstsq(B, flat, rcond=None)[0][0]
    lo = np.linalg.lstsq(B[:-2], flat[:-2], rcond=None)[0][0]
    return hi.reshape(vals.shape[1:]), lo.reshape(vals.shape[1:])


@single_blas_thread()
def contact_excess(R_1: float, R_2: float, rho: float = 1.0, L_max: int = 400) -> PairExcess:
    """The excess inertia of two spheres in contact (d = R_1 + R_2), extrapolated in L.

    At contact the motions that squeeze the gap converge like L^-2 (with powers of log L).
    Ten degrees from L_max/4 to L_max are fitted by the model of :func:`_extrapolation_basis` and
    its constant is taken. ``error`` is twice the change of that constant when the two highest
    degrees are left out (relative to the far-field sizes); against the closed forms of two
    equal spheres (zeta(3)) the true error at L_max = 400 is about 1e-9 relative.
    """
    d = R_1 + R_2
    Ls = np.unique(np.round(np.geomspace(L_max / 4, L_max, 10)).astype(int))
    hi, lo = extrapolate(Ls, [excess_at(int(L), R_1, R_2, d) for L in Ls])
    err = 2.0 * float(np.max(np.abs(hi - lo) / _scales(R_1, R_2, d)))
    v = rho * hi
    return PairExcess(*(float(x) for x in v), L=int(Ls[-1]), error=err)


#: The estimated relative error to which :func:`converged_contact_excess` takes a contact value:
#: ten times below the 1e-6 promised at contact.
CONTACT_TOL = 1e-7
#: The largest L_max it goes to (the ten degrees up to 3200 take about 40 s on a 2-core VM).
CONTACT_L_CAP = 3200


def converged_contact_excess(R_1: float, R_2: float, rho: float = 1.0,
                             tol: float = CONTACT_TOL) -> PairExcess:  # fmt: skip
    """:func:`contact_excess` at L_max = 400, 800, 1600, ... until its error is estimated
    within `tol`: its own estimate at 400 (relative to the far-field sizes, which at contact
    are at most the entries' sizes), or the change from the previous L_max relative to each
    coefficient whole (a self entry with its isolated added mass; the change bounds the
    previous value's error, and so, the extrapolation converging fast, this one's). Unequal
    spheres need more degrees, the gap's flow being finer on the smaller sphere's scale. At a
    fixed L_max = 400 the table of radius ratio 0.2 had been 1.9e-6 of the coefficient
    (6.3e-6 of the excess) off at contact, against a bispherical solution written apart by a
    reviewing helper (tests/test_bispherical.py). A RuntimeWarning, naming the radii, when
    CONTACT_L_CAP does not reach `tol`."""
    result = contact_excess(R_1, R_2, rho, L_max=400)
    L_max = 400
    isolated = rho * (2.0 / 3.0) * math.pi * np.array([R_1**3, R_2**3, 0.0, R_1**3, R_2**3, 0.0])
    while result.error > tol and L_max < CONTACT_L_CAP:
        L_max *= 2
        finer = contact_excess(R_1, R_2, rho, L_max=L_max)
        whole = np.abs(finer.values()) + isolated
        change = float(np.max(np.abs(finer.values() - result.values()) / whole))
        result = replace(finer, error=change)
    if result.error > tol:
        user_warning.warn(
            f"the contact coefficients of spheres of radii {R_1:g} and {R_2:g} are estimated "
            f"within {result.error:.1e} only (degrees to L = {L_max}; asked {tol:g}): the "
            f"smaller sphere's gap flow needs more; expect that error at and near contact"
        )
    return result
