"""``H`` from the independent reference: central differences of its equations at rest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from comparisons import reference
from comparisons.systems import reference_positions, reference_system
from comparisons.transfer.reduction import STRUCTURE_RTOL, eliminate
from comparisons.transfer.roles import roles, with_damping
from mjcf.builder import SystemConfig, mass_joint_name


@dataclass(frozen=True)
class _Point:
    """An 'input' frozen at one value, rate and acceleration: evaluates the EOM at a point."""

    s: float = 0.0
    sd: float = 0.0
    sdd: float = 0.0

    def value(self, t: float) -> float:
        return self.s

    def rate(self, t: float) -> float:
        return self.sd

    def accel(self, t: float) -> float:
        return self.sdd


def _reference_jacobians(config: SystemConfig, step: float = 1e-6):
    """``K, C, (g_s, g_sd, g_sdd)`` of the reference's accelerations at the rest state.

    Central differences of :class:`comparisons.reference` 's right-hand side (its sympy-derived
    Euler-Lagrange equations of Eqs. 3, 5, 7, 9, 12) in the state and in the commanded
    displacement, rate and acceleration.
    """
    r = roles(config)
    joint = mass_joint_name(config, r.driven)

    def model(inp: _Point):
        return reference.Equations(reference_system(config, {joint: inp}))

    m0 = model(_Point())
    nq = m0.nq
    y0 = np.zeros(2 * nq)
    y0[: m0.npos] = np.ravel(reference_positions(config))
    J = np.empty((nq, 2 * nq))
    for j in range(2 * nq):
        dy = np.zeros(2 * nq)
        dy[j] = step
        J[:, j] = (m0.rhs(0.0, y0 + dy)[nq:] - m0.rhs(0.0, y0 - dy)[nq:]) / (2 * step)
    gs = []
    for name in ("s", "sd", "sdd"):
        plus = model(_Point(**{name: step})).rhs(0.0, y0)[nq:]
        minus = model(_Point(**{name: -step})).rhs(0.0, y0)[nq:]
        gs.append((plus - minus) / (2 * step))
    return J[:, :nq], J[:, nq:], gs, m0


def analytic_transfer(
    config: SystemConfig, damping: float | None = None
) -> signal.TransferFunction:
    """``H(s) = X2'(s) / X1'(s)`` from the linearised reference Lagrangian (Sec. II.C, Eq. 7).

    The paper's ``X' = A X + B xi1`` with ``X = (x1, x2, xi2, x1', x2', xi2')`` and input ``xi1``
    (for the perpendicular configuration the y coordinates and ``eta``; the x motion decouples at
    linear order), linearised about the spheres at rest at their configured positions with both
    masses at 0, by central differences of :mod:`comparisons.reference` 's equations of motion
    (no MuJoCo). ``H = G_{x2' <- xi1} / G_{x1' <- xi1}``, biquadratic. `damping` overrides the
    compliant mass's damping ``c`` (Rayleigh, generalized force ``-c xi2'``).
    """
    config = with_damping(config, damping)
    r = roles(config)
    K, C, (g_s, g_sd, g_sdd), m0 = _reference_jacobians(config)
    scale = np.abs(g_sdd).max()
    if max(np.abs(g_s).max(), np.abs(g_sd).max()) > STRUCTURE_RTOL * scale:
        raise RuntimeError("reference: the commanded mass enters other than through xi1''")
    dim = m0.dim
    ax = 0 if r.axis == "x" else 1
    i_a, i_b = r.driven * dim + ax, r.passive * dim + ax
    j_b = m0.npos  # the only compliant displacement
    return eliminate(K, C, g_sdd, i_a, i_b, j_b, "reference")
