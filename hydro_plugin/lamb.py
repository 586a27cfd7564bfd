"""Lamb's coefficients for two spheres in an unbounded ideal fluid (Dear, Kelly, Choset, II-III).

Conventions, stated once for the whole package
----------------------------------------------
- Units are the paper's (consistent, unitless): lengths in model units, density rho in mass per
  volume, time in seconds. Nothing is rescaled.
- d > 0 is the distance between the two sphere centres; e = (p_2 - p_1) / d is the unit vector
  along the line of centres, from sphere 1 to sphere 2.
- The fluid kinetic energy of a pair is (Eqs. 3, 9, 12)

      T = 1/2 M_1 |v_1|^2 + 1/2 M_2 |v_2|^2 - N_x (e.v_1)(e.v_2) + N_y (v_1.v_2 - (e.v_1)(e.v_2))

  i.e. the line-of-centres components couple with -N_x and the perpendicular components with
  +N_y = N_x / 2. In the ``lamb`` variant M_i is split into a line-of-centres and a transverse
  value (see :func:`transverse_excess`).
- The isolated-sphere added mass (2/3) pi rho R_i^3 is not part of the fluid *force*: it is
  constant inertia and sits in the MuJoCo body mass. What the plugin adds is the configuration-
  dependent *excess* over it, and the coupling.

Coefficient variants
--------------------
``paper`` (default): Eqs. 3 and 9 as printed, the same M_i along and across the line of centres,

    M_i = m_i + (2/3) pi rho R_i^3 (1 + 3 R_1^3 R_2^3 / d^6).

``lamb``: Lamb (Hydrodynamics, Sec. 98) gives the transverse self term with 3/4 in place of 3,

    M_i^perp = m_i + (2/3) pi rho R_i^3 (1 + (3/4) R_1^3 R_2^3 / d^6),

while the line-of-centres value is the paper's. The paper uses the first for both directions
(Eq. 9 says "M_1 and M_2 are the same as in T_x"). The difference in M_i^perp is
(3 - 3/4) (2/3) pi rho R_i^3 R_1^3 R_2^3 / d^6 = (3/2) pi rho R_i^3 R_1^3 R_2^3 / d^6: for the
paper's R = 2 it is 0.055 % of the isolated added mass at d = 8 and 3.5 % at contact
(d = 4). docs/design.md gives its effect on the trajectories.
"""

from __future__ import annotations

import math

VARIANTS: tuple[str, ...] = ("paper", "lamb")


def added_mass(rho: float, R: float) -> float:
    """Isolated-sphere added mass (2/3) pi rho R^3 (the d -> infinity limit of M_i - m_i, Eq. 3)."""
    return 2.0 / 3.0 * math.pi * rho * R**3


def effective_mass(
    rho: float, R_i: float, R_1: float, R_2: float, d: float, m_i: float = 0.0
) -> float:
    """Effective mass M_i of Eq. 3 (line of centres), including the shell mass m_i."""
    return m_i + added_mass(rho, R_i) * (1.0 + 3.0 * R_1**3 * R_2**3 / d**6)


def longitudinal_excess(rho: float, R_i: float, R_1: float, R_2: float, d: float) -> float:
    """M_i(d) - m_i - (2/3) pi rho R_i^3 along the line of centres (Eq. 3).

    Equals 2 pi rho R_i^3 R1^3 R2^3 / d^6.
    """
    return 2.0 * math.pi * rho * R_i**3 * R_1**3 * R_2**3 / d**6


def transverse_excess(
    rho: float, R_i: float, R_1: float, R_2: float, d: float, variant: str
) -> float:
    """M_i^perp(d) - m_i - (2/3) pi rho R_i^3 across the line of centres (Eq. 9, or Lamb's 3/4)."""
    if variant == "paper":
        return longitudinal_excess(rho, R_i, R_1, R_2, d)
    if variant == "lamb":
        return 0.25 * longitudinal_excess(rho, R_i, R_1, R_2, d)
    raise ValueError(f"unknown coefficient variant {variant!r}; expected one of {VARIANTS}")


def N_x(rho: float, R_1: float, R_2: float, d: float) -> float:
    """Coupling along the line of centres, Eq. 3: N_x = 2 pi rho R1^3 R2^3 / |d|^3."""
    return 2.0 * math.pi * rho * R_1**3 * R_2**3 / abs(d) ** 3


def N_y(rho: float, R_1: float, R_2: float, d: float) -> float:
    """Coupling across the line of centres, Eq. 9: N_y = N_x / 2."""
    return 0.5 * N_x(rho, R_1, R_2, d)


def mean_force_x(rho: float, R_1: float, R_2: float, d: float, mean_x1dot_x2dot: float) -> float:
    """Magnitude of Lamb's mean force along the line of centres, Eq. 4.

    F_x = 6 pi rho R1^3 R2^3 / d^4 [x1' x2']; positive (in-phase velocities) means repulsion.
    """
    return 6.0 * math.pi * rho * R_1**3 * R_2**3 / d**4 * mean_x1dot_x2dot


def mean_force_y(rho: float, R_1: float, R_2: float, d: float, mean_y1dot_y2dot: float) -> float:
    """Magnitude of the mean force from transverse oscillation, Eq. 10.

    F_y = 3 pi rho R1^3 R2^3 / d^4 [y1' y2'], acting opposite to F_x: positive (in-phase) means
    attraction.
    """
    return 3.0 * math.pi * rho * R_1**3 * R_2**3 / d**4 * mean_y1dot_y2dot
