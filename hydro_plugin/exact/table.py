"""Two-sphere coefficient functions of separation, tabulated once per radius ratio, interpolated.

For a pair (i, j) let a = R_i / (R_i + R_j), b = 1 - a, s = d / (R_i + R_j) and eps = s - 1 (the
gap over R_i + R_j). The six excess entries of :class:`hydro_plugin.exact.coaxial.PairExcess`
are, in units of rho (R_i + R_j)^3, Lamb's leading far-field forms times a factor G(s) -> 1:

    alpha_i = 2 pi a^6 b^3 / s^6 G_0      alpha_j = 2 pi b^6 a^3 / s^6 G_1      (self, along e)
    C_x     = -2 pi a^3 b^3 / s^3 G_2                                           (e.C.e, Eq. 3)
    beta_i  = pi/2 a^6 b^3 / s^6 G_3      beta_j  = pi/2 b^6 a^3 / s^6 G_4      (self, across)
    C_y     = pi a^3 b^3 / s^3 G_5                                              (across, Eq. 9)

(Lamb, Sec. 98: the transverse self excess is 1/4 of the axial one; the paper's Eq. 9 has the
axial value.) The G are smooth in x = log(eps), so they are tabulated on uniform nodes in x from
eps_lo to eps_hi and interpolated by cubic splines (scipy's not-a-knot CubicSpline, stored as
plain piecewise-cubic coefficients). Near contact G = G(contact) + eps (p log eps + q) + ...
(the squeeze flow in the gap): on [0, eps_lo] that form is used with p, q matched to the
spline's value and slope at eps_lo, so G is C^1 and its derivative has the physical log
singularity at contact. Beyond eps_hi, G is held (G - 1 = O(s^-2) there). Inside contact
(d < R_i + R_j) the coefficients are held at their contact values and their derivatives are
zero, as in :func:`hydro_plugin.kernel.coefficients.pair_blocks`.

:func:`evaluate` uses only floats and arrays (its helper is ``register_jitable``), so a numba kernel
can compile it as it stands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numba.extending import register_jitable
from scipy.interpolate import CubicSpline

from hydro_plugin.exact.blas_threads import single_blas_thread
from hydro_plugin.exact.coaxial import CONTACT_TOL, converged_contact_excess, pair_excess
from hydro_plugin.exact.disk_cache import on_disk

#: Powers of s in the leading forms of (alpha_i, alpha_j, C_x, beta_i, beta_j, C_y).
POWERS = np.array([6.0, 6.0, 3.0, 6.0, 6.0, 3.0])


def leading_forms(a: float) -> np.ndarray:
    """Lamb's leading coefficients (times s^-POWERS) of the six entries, rho (R_i+R_j)^3 = 1."""
    b = 1.0 - a
    p = a**3 * b**3
    return np.array(
        [2 * math.pi * a**3 * p, 2 * math.pi * b**3 * p, -2 * math.pi * p,
         0.5 * math.pi * a**3 * p, 0.5 * math.pi * b**3 * p, math.pi * p]
    )  # fmt: skip


@dataclass(frozen=True)
class PairTable:
    """The tabulated G of one radius fraction a = R_i / (R_i + R_j); see the module docstring.

    coef[k, n, :] are c0..c3 of G_k = sum c_p (x - x_n)^p on [x_n, x_n + h], x_n = x0 + n h;
    contact[k] = G_k at contact; near[k] = (p, q); lead[k] = leading form coefficient.
    """

    a: float
    x0: float
    h: float
    coef: np.ndarray
    contact: np.ndarray
    near: np.ndarray
    lead: np.ndarray
    eps_lo: float
    eps_hi: float
    tol: float

    @cached_property
    def packed(self) -> np.ndarray:
        """The table as one flat float64 array, what :func:`evaluate` reads: [x0, h, eps_lo,
        eps_hi, n_int, lead (6), contact (6), near (6 x 6), coef (6 x n_int x 4)] (read-only)."""
        n_int = self.coef.shape[1]
        head = [self.x0, self.h, self.eps_lo, self.eps_hi, float(n_int)]
        flat = np.concatenate(
            [head, self.lead, self.contact, np.ravel(self.near), np.ravel(self.coef)]
        ).astype(np.float64)
        flat.setflags(write=False)
        return flat

    def arrays(self) -> tuple:
        """(packed,): what :func:`evaluate` takes before (rho, R_i, R_j, d)."""
        return (self.packed,)


#: Number of terms of the near-contact form (see :func:`near_basis`).
NEAR_TERMS = 6


def near_basis(eps: float) -> np.ndarray:
    """Rows: the near-contact terms eps log eps, eps, eps^1.5, eps^2 log eps, eps^2, eps^2.5
    (G - G(contact) = sum_p c_p term_p), and their d/deps. eps log eps is the squeeze flow in
    the gap (axial motions); the transverse motions show eps^1.5 instead (found by fitting
    converged solves down to eps = 1e-4; test_interpolant_matches_direct_solves checks the
    interpolant at eps = 2e-4)."""
    le = math.log(eps)
    r = math.sqrt(eps)
    return np.array(
        [[eps * le, eps, eps * r, eps * eps * le, eps * eps, eps * eps * r],
         [le + 1.0, 1.0, 1.5 * r, eps * (2.0 * le + 1.0), 2.0 * eps, 2.5 * eps * r]]
    )  # fmt: skip


def _near_contact_fit(x, G, G0, n_fit: int) -> np.ndarray:
    """c (6, NEAR_TERMS) of the near-contact form: equal to the node value at eps_lo = e^x0 (so
    G is continuous there), least squares on the nodes eps_lo..e^x[n_fit]."""
    e0 = math.exp(x[0])
    C = near_basis(e0)[:1]  # the value row
    Z = np.linalg.svd(C)[2][1:].T  # (NEAR_TERMS, NEAR_TERMS - 1) null space of the constraint
    rows = np.array([near_basis(math.exp(xk))[0] for xk in x[1 : n_fit + 1]])
    out = np.empty((G.shape[0], NEAR_TERMS))
    for k in range(G.shape[0]):
        c_p = np.linalg.lstsq(C, [G[k, 0] - G0[k]], rcond=None)[0]
        resid = G[k, 1 : n_fit + 1] - G0[k] - rows @ c_p
        y = np.linalg.lstsq(rows @ Z, resid, rcond=None)[0]
        out[k] = c_p + Z @ y
    return out


def build_table(
    a: float,
    eps_lo: float = 1e-3,
    eps_hi: float = 1e4,
    h: float = 0.05,
    tol: float = 1e-11,
    contact_tol: float = CONTACT_TOL,
) -> PairTable:
    """Tabulate G for radius fraction a in (0, 1) with direct solves (coaxial.pair_excess at
    relative tolerance ``tol``) on the nodes, and the contact values by L-extrapolation to
    ``contact_tol`` (coaxial.converged_contact_excess); kept on disk for the next process
    (:mod:`hydro_plugin.exact.disk_cache`)."""
    if not 0.0 < a < 1.0:
        raise ValueError(f"radius fraction a = R_i/(R_i + R_j) must be in (0, 1), got {a}")
    ends, coef, contact, near, lead = _table_arrays(
        float(a), float(eps_lo), float(eps_hi), float(h), float(tol), float(contact_tol)
    )
    return PairTable(a=a, x0=float(ends[0]), h=h, coef=coef, contact=contact, near=near,
                     lead=lead, eps_lo=eps_lo, eps_hi=float(ends[1]), tol=tol)  # fmt: skip


@on_disk("pair_table")
@single_blas_thread()
def _table_arrays(a: float, eps_lo: float, eps_hi: float, h: float, tol: float,
                  contact_tol: float) -> tuple:  # fmt: skip
    """The arrays of :func:`build_table`'s table: ([x0, eps_hi on the last node], coef,
    contact, near, lead)."""
    R_1, R_2 = a, 1.0 - a
    lead = leading_forms(a)
    x_lo, x_hi = math.log(eps_lo), math.log(eps_hi)
    n = int(math.ceil((x_hi - x_lo) / h)) + 1
    x = x_lo + h * np.arange(n)
    G = np.empty((6, n))
    for k, xk in enumerate(x):
        s = 1.0 + math.exp(xk)
        G[:, k] = pair_excess(R_1, R_2, s, tol=tol).values() * s**POWERS / lead
    G0 = converged_contact_excess(R_1, R_2, tol=contact_tol).values() / lead
    if a == 0.5:  # equal spheres: the two self entries are one function
        for g in (G, G0):
            g[[0, 1]] = g[[1, 0]] = 0.5 * (g[0] + g[1])
            g[[3, 4]] = g[[4, 3]] = 0.5 * (g[3] + g[4])
    near = _near_contact_fit(x, G, G0, n_fit=int(round(math.log(5.0) / h)))
    slope = eps_lo * (near @ near_basis(eps_lo)[1])  # dG/dx of the near form at x_lo: C^1
    spline = CubicSpline(x, G, axis=1, bc_type=((1, slope), "not-a-knot"))
    coef = np.ascontiguousarray(np.transpose(spline.c[::-1], (2, 1, 0)))  # (6, n-1, 4)
    return np.array([x_lo, math.exp(x[-1])]), coef, G0, near, lead


#: Offsets of the parts of :attr:`PairTable.packed`.
_LEAD, _CONTACT, _NEAR, _COEF = 5, 11, 17, 53


@register_jitable
def _entry(T, k, p, powered, where):
    """Entry k of the six in units of rho (R_i + R_j)^3 and its s-derivative, lead_k s^-p G_k,
    from the packed table T. `where` locates s: (held, near_form, s, eps, le, r, idx, t,
    beyond) from :func:`evaluate`; `powered` = s^-p (1 when held)."""
    held, near_form, s, eps, le, r, idx, t, beyond = where
    if held:
        return T[_LEAD + k] * T[_CONTACT + k], 0.0
    if near_form:
        c = _NEAR + 6 * k
        c0, c1, c2, c3, c4, c5 = T[c], T[c + 1], T[c + 2], T[c + 3], T[c + 4], T[c + 5]
        G = T[_CONTACT + k] + eps * (c0 * le + c1 + c2 * r + eps * (c3 * le + c4 + c5 * r))
        dG = (
            c0 * (le + 1.0)
            + c1
            + 1.5 * c2 * r
            + eps * (c3 * (2.0 * le + 1.0) + 2.0 * c4 + 2.5 * c5 * r)
        )
    else:
        c = _COEF + 4 * (k * int(T[4]) + idx)
        c0, c1, c2, c3 = T[c], T[c + 1], T[c + 2], T[c + 3]
        G = c0 + t * (c1 + t * (c2 + t * c3))
        dG = 0.0 if beyond else (c1 + t * (2.0 * c2 + t * 3.0 * c3)) / eps
    base = T[_LEAD + k] * powered
    return base * G, base * (dG - p / s * G)


def evaluate(T, rho, R_i, R_j, d):
    """The 12 numbers of :func:`hydro_plugin.kernel.coefficients.pair_blocks` from the packed
    table T (:attr:`PairTable.packed`) whose a is R_i / (R_i + R_j): (phi_i, phi_j, phi_c,
    psi_i, psi_j, psi_c) of the blocks S_i = phi_i I + psi_i e e^T, S_j, C (beyond the isolated
    added masses), then their d-derivatives; held at contact (zero derivatives) when
    d <= R_i + R_j. Allocates nothing: the plugin calls it for every pair at every evaluation."""
    x0, h, eps_lo, n_int = T[0], T[1], T[2], int(T[4])
    D = R_i + R_j
    s = d / D
    held = s <= 1.0
    eps = 0.0 if held else s - 1.0
    near_form = not held and eps < eps_lo
    le = math.log(eps) if not held else 0.0
    r = math.sqrt(eps)
    idx, t, beyond = 0, 0.0, False
    if not held and not near_form:
        x = le
        idx = int((x - x0) / h)
        if idx >= n_int:
            idx = n_int - 1
            x = x0 + h * n_int  # held beyond eps_hi
            beyond = True
        t = x - (x0 + h * idx)
    where = (held, near_form, s, eps, le, r, idx, t, beyond)
    inv = 1.0 if held else 1.0 / s
    inv3 = inv * inv * inv
    inv6 = inv3 * inv3
    a_i, da_i = _entry(T, 0, 6.0, inv6, where)
    a_j, da_j = _entry(T, 1, 6.0, inv6, where)
    c_x, dc_x = _entry(T, 2, 3.0, inv3, where)
    b_i, db_i = _entry(T, 3, 6.0, inv6, where)
    b_j, db_j = _entry(T, 4, 6.0, inv6, where)
    c_y, dc_y = _entry(T, 5, 3.0, inv3, where)
    scale = rho * D**3
    values = (a_i, a_j, c_x, b_i, b_j, c_y)
    return pair_blocks_of(values, (da_i, da_j, dc_x, db_i, db_j, dc_y), scale, scale / D)


@register_jitable
def pair_blocks_of(values, derivatives, scale, dscale):
    """The 12 numbers of :func:`hydro_plugin.kernel.coefficients.pair_blocks` from a pair's
    (alpha_i, alpha_j, C_x, beta_i, beta_j, C_y) (:class:`hydro_plugin.exact.coaxial.PairExcess`
    order) and their derivatives in some variable, times `scale` and `dscale` (the factor that
    turns those derivatives into d/dd): S_i = beta_i I + (alpha_i - beta_i) e e^T, S_j alike,
    C = C_y I + (C_x - C_y) e e^T."""
    a_i, a_j, c_x, b_i, b_j, c_y = values
    da_i, da_j, dc_x, db_i, db_j, dc_y = derivatives
    return (
        scale * b_i, scale * b_j, scale * c_y,
        scale * (a_i - b_i), scale * (a_j - b_j), scale * (c_x - c_y),
        dscale * db_i, dscale * db_j, dscale * dc_y,
        dscale * (da_i - db_i), dscale * (da_j - db_j), dscale * (dc_x - dc_y),
    )  # fmt: skip


#: Radius fractions are keyed to this many digits (tables are shared by equal ratios).
_KEY_DIGITS = 12


@lru_cache(maxsize=64)
def table_for(a_key: float) -> PairTable:
    """The table of radius fraction a_key <= 1/2 (built on first use, then cached)."""
    return build_table(a_key)


def exact_pair_blocks(rho: float, R_i: float, R_j: float, d: float) -> tuple:
    """Converged ideal-flow blocks of a pair, in the form of
    :func:`hydro_plugin.kernel.coefficients.pair_blocks`: (phi_i, phi_j, phi_c, psi_i, psi_j,
    psi_c, dphi_i, dphi_j, dphi_c, dpsi_i, dpsi_j, dpsi_c), beyond the isolated added masses.

    The table of the smaller sphere's fraction is used (one table serves both orders, so
    swapping the spheres swaps the self blocks exactly).
    """
    if not (R_i > 0 and R_j > 0):
        raise ValueError(f"radii must be positive, got R_i={R_i}, R_j={R_j}")
    a = R_i / (R_i + R_j)
    swap = a > 0.5
    key = round(1.0 - a if swap else a, _KEY_DIGITS)
    table = table_for(key)
    if not swap:
        return evaluate(*table.arrays(), rho, R_i, R_j, d)
    v = evaluate(*table.arrays(), rho, R_j, R_i, d)
    return (v[1], v[0], v[2], v[4], v[3], v[5], v[7], v[6], v[8], v[10], v[9], v[11])
