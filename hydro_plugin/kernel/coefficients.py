"""Lamb's coefficients for a pair of spheres in an unbounded ideal fluid (paper, Secs. II-III).

Conventions, stated once for the whole package
----------------------------------------------
- Units are the paper's (consistent, unitless): lengths in model units, density rho in mass per
  volume, time in seconds. Nothing is rescaled.
- d > 0 is the distance between the sphere centres; e = (p_j - p_i) / d is the unit vector along
  the line of centres, from sphere i to sphere j.
- The fluid kinetic energy of a pair in excess of the isolated added masses is (Eqs. 3, 9, 12)

      T_ij = 1/2 v_i.S_i v_i + 1/2 v_j.S_j v_j + v_i.C v_j,

  every block of the form B = phi(d) I + psi(d) e e^T:
  S_i has phi = beta_i (transverse self excess), psi = alpha_i - beta_i (alpha_i: along the line);
  C has phi = N_y and psi = -(N_x + N_y), so e.C e = -N_x (Eq. 3) and C = +N_y across (Eq. 9).
  This is Eq. 12 (T_x along the turning line of centres plus T_y across it, Eq. 11) written with
  the projector e e^T instead of the angle theta, which also makes it valid in three dimensions.
- The isolated-sphere added mass (2/3) pi rho R^3 is constant inertia that MuJoCo carries in the
  body mass (declaration ``bodymass="shell+added"``); the kernel adds the rest.
- Contact: the series diverges as d -> 0, so every coefficient is evaluated at max(d, R_i + R_j)
  and its d-derivative is zero inside that distance. The clamped energy is still a Lagrangian.

Variants (codes for the compiled kernel)
----------------------------------------
``PAPER`` (0): Eqs. 3 and 9 as printed, the same self excess along and across the line of centres,
M_i = m_i + (2/3) pi rho R_i^3 (1 + 3 R_1^3 R_2^3 / d^6).
``LAMB`` (1): Lamb (Hydrodynamics, Sec. 98) has 3/4 in place of 3 across the line of centres.
``EXACT`` (2): the converged ideal-flow coefficients of :mod:`hydro_plugin.exact`, tabulated per
pair (:mod:`hydro_plugin.kernel.exact`); :func:`pair_blocks` serves PAPER and LAMB only.
"""

from __future__ import annotations

import math

from hydro_plugin.kernel.jit import kernel
from mjcf import schema

PAPER = 0
LAMB = 1
EXACT = 2  # converged coefficients, tabulated per pair (hydro_plugin.kernel.exact)
VARIANT_CODES = {"paper": PAPER, "lamb": LAMB, "exact": EXACT}


#: Isolated-sphere added mass (2/3) pi rho R^3 (Eq. 3 as d -> infinity); the MJCF body-mass
#: convention and the kernel share this one definition.
added_mass = kernel(schema.isolated_added_mass)


@kernel
def longitudinal_excess(rho: float, R_i: float, R_1: float, R_2: float, d: float) -> float:
    """alpha_i = M_i(d) - m_i - (2/3) pi rho R_i^3 along the line of centres (Eq. 3):
    2 pi rho R_i^3 R_1^3 R_2^3 / d^6."""
    return 2.0 * math.pi * rho * R_i**3 * R_1**3 * R_2**3 / d**6


@kernel
def transverse_excess(rho: float, R_i: float, R_1: float, R_2: float, d: float, variant: int):
    """beta_i = M_i^perp(d) - m_i - (2/3) pi rho R_i^3 across the line of centres (Eq. 9 as
    printed for PAPER; Lamb's 3/4 in place of 3 for LAMB)."""
    alpha = longitudinal_excess(rho, R_i, R_1, R_2, d)
    return 0.25 * alpha if variant == LAMB else alpha


@kernel
def effective_mass(rho: float, R_i: float, R_1: float, R_2: float, d: float, m_i: float = 0.0):
    """M_i of Eq. 3 (line of centres): shell mass m_i, isolated added mass and alpha_i."""
    return m_i + added_mass(rho, R_i) + longitudinal_excess(rho, R_i, R_1, R_2, d)


@kernel
def N_x(rho: float, R_1: float, R_2: float, d: float) -> float:
    """Coupling along the line of centres, Eq. 3: N_x = 2 pi rho R_1^3 R_2^3 / |d|^3."""
    return 2.0 * math.pi * rho * R_1**3 * R_2**3 / abs(d) ** 3


@kernel
def N_y(rho: float, R_1: float, R_2: float, d: float) -> float:
    """Coupling across the line of centres, Eq. 9: N_y = N_x / 2."""
    return 0.5 * N_x(rho, R_1, R_2, d)


@kernel
def mean_force_x(rho: float, R_1: float, R_2: float, d: float, mean_x1dot_x2dot: float):
    """Lamb's mean force along the line of centres, Eq. 4:
    F_x = 6 pi rho R_1^3 R_2^3 / d^4 [x1' x2']; positive (in-phase velocities) means repulsion.
    It is -dN_x/dd [x1' x2']."""
    return 6.0 * math.pi * rho * R_1**3 * R_2**3 / d**4 * mean_x1dot_x2dot


@kernel
def mean_force_y(rho: float, R_1: float, R_2: float, d: float, mean_y1dot_y2dot: float):
    """Mean force from transverse oscillation, Eq. 10:
    F_y = 3 pi rho R_1^3 R_2^3 / d^4 [y1' y2'], acting opposite to F_x (in-phase: attraction)."""
    return 3.0 * math.pi * rho * R_1**3 * R_2**3 / d**4 * mean_y1dot_y2dot


@kernel
def pair_blocks(rho: float, R_i: float, R_j: float, d: float, variant: int):
    """The blocks (S_i, S_j, C) of a pair as 12 numbers: phi (3), psi (3), dphi/dd (3), dpsi/dd (3).

    Coefficients of Eqs. 3 and 9 (with the variant's transverse self term) at max(d, R_i + R_j);
    S ~ d^-6 and C ~ d^-3, so their derivatives are -6/d and -3/d times themselves, and zero
    inside the contact distance.
    """
    contact = R_i + R_j
    dc = max(d, contact)
    n_x = N_x(rho, R_i, R_j, dc)
    inv = 1.0 / dc
    inv3 = inv * inv * inv
    # longitudinal_excess is N_x R_i^3 / d^3 (Eq. 3), written so to save its divisions: the
    # plugin evaluates every pair at every step
    alpha_i = n_x * (R_i * R_i * R_i) * inv3
    alpha_j = n_x * (R_j * R_j * R_j) * inv3
    fraction = 0.25 if variant == LAMB else 1.0  # transverse_excess / longitudinal_excess
    beta_i = fraction * alpha_i
    beta_j = fraction * alpha_j
    n_y = 0.5 * n_x  # Eq. 9
    phi0, phi1, phi2 = beta_i, beta_j, n_y
    psi0, psi1, psi2 = alpha_i - beta_i, alpha_j - beta_j, -(n_x + n_y)
    if d < contact:
        return (phi0, phi1, phi2, psi0, psi1, psi2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    s6, s3 = -6.0 * inv, -3.0 * inv  # d = dc here
    return (
        phi0, phi1, phi2, psi0, psi1, psi2,
        s6 * phi0, s6 * phi1, s3 * phi2, s6 * psi0, s6 * psi1, s3 * psi2,
    )  # fmt: skip
