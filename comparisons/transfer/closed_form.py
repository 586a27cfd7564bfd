"""The closed-form transfer function, its attraction band and the leading-order mean force.

Closed form
-----------
At the rest configuration the inertia is constant and every velocity-dependent force is
quadratic, so only the spring and the inertia survive linearisation. With the passive sphere's
effective mass ``M2`` (Eq. 3; for transverse motion the ``M2`` of Eq. 9, which differs only in
the ``"lamb"`` variant), its internal mass ``mu2``, stiffness ``k``, damping ``c`` and the coupling
``n`` of the Lagrangian's cross term ``-n v1 v2`` (``n = N_x`` along the line of centres, Eq. 3;
``n = -N_y = -N_x / 2`` across it, Eq. 9), the passive sphere's two equations give ::

    H(s) = n (mu2 s^2 + c s + k) / (M2 mu2 s^2 + (M2 + mu2) (c s + k)).

It is independent of the driven sphere (``mu1``, ``M1``): whatever moves sphere 1, sphere 2 answers
through the fluid coupling. Undamped, ``H`` is real on the imaginary axis with

    zero  omega_z = sqrt(k / mu2)                   (the compliant mass's own resonance),
    pole  omega_p = sqrt(k (M2 + mu2) / (M2 mu2))  = omega_z sqrt(1 + mu2 / M2) > omega_z,

and its phase is exactly 0 or pi: pi (x2' against x1') between them, 0 outside (line case).

Sign conventions and units
--------------------------
Frequencies in rad/s, phases in rad. ``phase = arg H`` is the phase *lead* of x2' over x1':
``x1' = a cos(w t)`` gives ``x2' = |H| a cos(w t + phase)``, and the mean product is
``[x1' x2'] = a^2 |H| cos(phase) / 2``.

* Along the line of centres (``line_compliant``), Eq. 4: the mean force is *repulsive* for
  ``[x1' x2'] > 0`` and attractive otherwise, i.e. attraction where ``|phase| > pi / 2`` (the
  velocities more than a quarter period apart).
* Across it (``perpendicular``), Eq. 10 acts opposite to Eq. 4 ("the spheres experience attraction
  when y1' and y2' are in phase by at least a quarter cycle", i.e. within a quarter period of each
  other): attraction where ``|phase| < pi / 2``. There ``n < 0``, so ``H`` is negative (phase pi,
  out of phase, repulsion) at low and high frequency, as Fig. 7 says.

In both cases the attraction band is ``{w : g(w^2) < 0}`` with
``g(u) = (k - mu2 u)(B k - M2 mu2 u) + B c^2 u`` and ``B = M2 + mu2``: undamped it is exactly
``(omega_z, omega_p)``; damping narrows it and removes it once ``c`` is large enough.

This is the paper's criterion: the sign of the cross-term forces of Eqs. 4 and 10 alone. The
d-dependence of the effective masses (the ``3 R1^3 R2^3 / d^6`` of Eq. 3, Eq. 9) adds a mean force
that always attracts, ``2 kappa pi rho R_i^3 R1^3 R2^3 / d^7 [v_i^2]`` per sphere (``kappa = 3``;
``3/4`` across the line in the ``"lamb"`` variant). Relative to the cross term it weighs
``(R^3 / d^3)(1 + |H|^2) / |H|`` along the line and ``2 kappa / 3`` times that across it, which is
*not* small because ``|H|`` is only a few percent: for ``line_compliant`` the full dynamics
also attract just below ``omega_z``, and for ``perpendicular`` in the ``"paper"`` variant the
self term can outweigh the out-of-phase repulsion (``tests/test_transfer.py`` measures both with
MuJoCo rollouts). :func:`mean_radial_force` gives the leading-order mean force with both terms.

Every coefficient (``M_i``, ``N_x``, ``N_y``, the mean forces and the ``d``-derivatives of the
self terms) comes from :mod:`hydro_plugin.kernel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from comparisons.transfer.roles import roles, with_damping
from hydro_plugin import kernel
from mjcf.builder import SystemConfig


@dataclass(frozen=True)
class ClosedForm:
    """Parameters of the closed-form ``H`` (module docstring): the passive sphere's effective
    mass ``M2`` (Eq. 3 or 9), its internal mass ``mu2``, spring ``k`` and damping ``c`` (Eq. 7),
    and the signed coupling ``n`` of the Lagrangian's cross term ``-n v1 v2`` (Eqs. 3, 9)."""

    n: float
    M2: float
    mu2: float
    k: float
    c: float

    @property
    def num(self) -> list[float]:
        return [self.n * self.mu2, self.n * self.c, self.n * self.k]

    @property
    def den(self) -> list[float]:
        B = self.M2 + self.mu2
        return [self.M2 * self.mu2, B * self.c, B * self.k]


def closed_form_coefficients(config: SystemConfig, damping: float | None = None) -> ClosedForm:
    """``n, M2, mu2, k, c`` of the closed-form ``H`` from the paper's formulas (Eqs. 3, 7, 9).

    ``M2`` is the passive sphere's effective mass along the line of centres (Eq. 3) or across it
    (Eq. 9: the ``"lamb"`` variant's transverse self term); ``n = N_x`` along, ``-N_y`` across.
    """
    if config.variant not in ("paper", "lamb"):
        raise ValueError(
            f"{config.name}: the closed-form transfer function is written for the paper's "
            f"series (variants 'paper', 'lamb'), not {config.variant!r}; use the numeric "
            f"linearisation (comparisons.transfer.mujoco_transfer)"
        )
    config = with_damping(config, damping)
    r = roles(config)
    sa, sb = config.spheres[r.driven], config.spheres[r.passive]
    rho, d = float(config.rho), math.dist(sa.position, sb.position)
    R1, R2 = float(config.spheres[0].R), float(config.spheres[1].R)
    if r.along_line:
        M2 = kernel.effective_mass(rho, float(sb.R), R1, R2, d, float(sb.m))
        n = kernel.N_x(rho, R1, R2, d)
    else:
        code = kernel.VARIANT_CODES[config.variant]
        excess = kernel.transverse_excess(rho, float(sb.R), R1, R2, d, code)
        M2 = float(sb.m) + kernel.added_mass(rho, float(sb.R)) + excess
        n = -kernel.N_y(rho, R1, R2, d)
    return ClosedForm(n=n, M2=M2, mu2=sb.mass.mu, k=sb.mass.k, c=sb.mass.damping)


def closed_form_transfer(
    config: SystemConfig, damping: float | None = None
) -> signal.TransferFunction:
    """``H(s) = n (mu2 s^2 + c s + k) / (M2 mu2 s^2 + (M2 + mu2)(c s + k))`` (module docstring)."""
    cf = closed_form_coefficients(config, damping)
    return signal.TransferFunction(cf.num, cf.den)


def zero_pole(config: SystemConfig) -> tuple[float, float]:
    """Undamped zero and pole of ``H`` (rad/s): ``sqrt(k / mu2)`` and
    ``sqrt(k (M2 + mu2) / (M2 mu2))``, the edges of the attraction band (Eqs. 4, 10)."""
    cf = closed_form_coefficients(config, 0.0)
    return math.sqrt(cf.k / cf.mu2), math.sqrt(cf.k * (cf.M2 + cf.mu2) / (cf.M2 * cf.mu2))


def attraction_band(
    config: SystemConfig, damping: float | None = 0.0
) -> tuple[float, float] | None:
    """Input frequencies (rad/s) at which the linear response makes the spheres attract.

    Along the line of centres (Eq. 4) that is where ``|phase(H)| > pi / 2`` (x1' and x2' more
    than a quarter period apart, ``[x1' x2'] < 0``); across it (Eq. 10) where
    ``|phase(H)| < pi / 2`` (within a quarter period, ``[y1' y2'] > 0``). Both are the interval
    where ``g(w^2) = (k - mu2 w^2)(B k - M2 mu2 w^2) + B c^2 w^2 < 0``, ``B = M2 + mu2``.
    Undamped (the default, ``damping=0.0``) its edges are the zero and the pole of ``H``,
    :func:`zero_pole`; otherwise the roots of the quadratic ``g``. ``damping=None`` keeps the
    configuration's own damping. Returns None when there is no such band.
    """
    cf = closed_form_coefficients(config, damping)
    if cf.k <= 0.0:
        return None
    if cf.c == 0.0:
        return zero_pole(config)
    B = cf.M2 + cf.mu2
    a2 = cf.M2 * cf.mu2**2
    beta = cf.k * cf.mu2 * (B + cf.M2) - B * cf.c**2
    c0 = B * cf.k**2
    disc = beta**2 - 4.0 * a2 * c0
    if beta <= 0.0 or disc <= 0.0:
        return None
    u_hi = (beta + math.sqrt(disc)) / (2.0 * a2)
    u_lo = c0 / (a2 * u_hi)
    return math.sqrt(u_lo), math.sqrt(u_hi)


def attraction(config: SystemConfig, phase: np.ndarray | float) -> np.ndarray | bool:
    """Whether a phase offset ``phase = arg(X2'/X1')`` (rad) attracts (Eq. 4 or Eq. 10)."""
    c = np.cos(phase)
    return c < 0 if roles(config).along_line else c > 0


def mean_radial_force(
    config: SystemConfig, w: np.ndarray | float, damping: float | None = None
) -> np.ndarray:
    """Leading-order period-averaged force on the passive sphere along the line of centres, per
    unit mean-square velocity ``[v1^2]`` of the driven sphere; positive = repulsion.

    From the linear response ``v2 = H v1`` (closed form) at input frequencies `w` (rad/s) and
    the configured separation ``d``: along the line (Eqs. 3, 4)
    ``6 pi rho R1^3 R2^3 / d^4 (|H| cos(phase) - (R1^3 + R2^3 |H|^2) / d^3)``, across it (Eqs. 9,
    10) ``-3 pi rho R1^3 R2^3 / d^4 (|H| cos(phase) + (2 kappa / 3)(R1^3 + R2^3 |H|^2) / d^3)``
    (``R1`` the driven sphere's radius). The first terms are Eqs. 4 and 10, the second the
    ``dM_i/dd`` self terms (module docstring), ``1/2 dM_a/dd + 1/2 dM_b/dd |H|^2`` with the
    kernel's pair-block derivatives (along: ``dalpha_i/dd``; across: ``dbeta_i/dd``). Mean forces
    of the internal masses vanish.
    """
    config = with_damping(config, damping)
    r = roles(config)
    cf = closed_form_coefficients(config)
    sa, sb = config.spheres[r.driven], config.spheres[r.passive]
    rho, d = float(config.rho), math.dist(sa.position, sb.position)
    Ra, Rb = float(sa.R), float(sb.R)
    s = 1j * np.asarray(w, dtype=float)
    h = np.polyval(cf.num, s) / np.polyval(cf.den, s)
    cross = h.real  # |H| cos(phase) = [v1 v2] / [v1^2]
    blocks = kernel.pair_blocks(rho, Ra, Rb, d, kernel.VARIANT_CODES[config.variant])
    dphi_a, dphi_b, dpsi_a, dpsi_b = blocks[6], blocks[7], blocks[9], blocks[10]
    if r.along_line:  # Eq. 4; self blocks along e: alpha_i = phi_i + psi_i
        dM_a, dM_b = dphi_a + dpsi_a, dphi_b + dpsi_b
        cross_force = kernel.mean_force_x(rho, Ra, Rb, d, 1.0) * cross
    else:  # Eq. 10, opposite to Eq. 4; self blocks across e: beta_i = phi_i
        dM_a, dM_b = dphi_a, dphi_b
        cross_force = -kernel.mean_force_y(rho, Ra, Rb, d, 1.0) * cross
    return cross_force + 0.5 * (dM_a + dM_b * np.abs(h) ** 2)
