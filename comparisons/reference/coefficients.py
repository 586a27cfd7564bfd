"""The reference's coefficient interface: a pair's fluid coefficients as functions of separation.

Any coefficient variant can be checked against the reference through this interface. A
:class:`Coefficients` object gives, for the densities, radii and centre distance d of a pair,
the six coefficients beyond the isolated added masses (2/3) pi rho R_i^3 and their
d-derivatives (:class:`PairCoefficients`):

- along the line of centres (Eq. 3): the self excesses ``alpha_i = M_i - m_i - (2/3) pi rho
  R_i^3`` and the coupling ``C_x = -N_x`` (the coefficient of ``a1 a2`` in ``T_x``);
- across it (Eq. 9): the self excesses ``beta_i`` and the coupling ``C_y = N_y``.

The fluid kinetic energy of the pair is then (Eq. 12, written with the projector e e^T)
``T = 1/2 sum_i (m_i + (2/3) pi rho R_i^3) |v_i|^2 + 1/2 v_1.S_1 v_1 + 1/2 v_2.S_2 v_2 +
v_1.C v_2`` with ``S_i = beta_i I + (alpha_i - beta_i) e e^T``, ``C = C_y I + (C_x - C_y) e e^T``
(the same form as ``hydro_plugin.kernel.coefficients.pair_blocks``; the symmetry argument of
docs/exact.md shows that the exact solution has exactly this form).

Implementations:

- :data:`PAPER`, :data:`LAMB`: the truncated series, written here from the paper's Eqs. 3 and 9
  (``alpha_i = 2 pi rho R_i^3 R_1^3 R_2^3 / d^6``, ``N_x = 2 pi rho R_1^3 R_2^3 / d^3``,
  ``N_y = N_x / 2``; ``beta_i = alpha_i`` in the paper, ``alpha_i / 4`` in Lamb, Sec. 98), so
  the reference stays independent of the plugin's kernel;
- :data:`EXACT`: the converged ideal-flow coefficients of :mod:`hydro_plugin.exact` (a multipole
  solution of the potential problem, tabulated over separation; derived independently of the
  plugin's kernel and checked against the zeta(3) closed forms at contact in tests/test_exact.py).

Every implementation holds its coefficients at contact (``d <= R_1 + R_2``) with zero
derivatives, as the plugin does; the reference's runs stop at contact anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

#: Names of the six coefficients, in the order of :class:`PairCoefficients`.
NAMES = ("alpha_1", "alpha_2", "C_x", "beta_1", "beta_2", "C_y")


@dataclass(frozen=True)
class PairCoefficients:
    """``value``: (alpha_1, alpha_2, C_x, beta_1, beta_2, C_y) beyond the isolated added masses
    (module docstring); ``slope``: their derivatives with respect to d. Arrays of shape (6,)."""

    value: np.ndarray
    slope: np.ndarray

    def blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(phi, psi, dphi/dd, dpsi/dd) of the blocks (S_1, S_2, C) = phi I + psi e e^T."""
        a1, a2, cx, b1, b2, cy = self.value
        da1, da2, dcx, db1, db2, dcy = self.slope
        return (
            np.array([b1, b2, cy]),
            np.array([a1 - b1, a2 - b2, cx - cy]),
            np.array([db1, db2, dcy]),
            np.array([da1 - db1, da2 - db2, dcx - dcy]),
        )


@runtime_checkable
class Coefficients(Protocol):
    """A pair's coefficient functions of separation (module docstring)."""

    name: str

    def at(self, rho: float, R_1: float, R_2: float, d: float) -> PairCoefficients:
        """The six coefficients and their d-derivatives at centre distance d."""
        ...


@dataclass(frozen=True)
class Truncated:
    """The paper's truncated series (Eqs. 3 and 9): self excesses ~ d^-6, couplings ~ d^-3.

    ``transverse``: beta_i / alpha_i, 1 in the paper (its Eq. 9 uses the M_i of Eq. 3) and 1/4
    in Lamb (Sec. 98: ``(3/4) R_1^3 R_2^3 / d^6`` in place of ``3 R_1^3 R_2^3 / d^6``).
    """

    name: str
    transverse: float

    def at(self, rho: float, R_1: float, R_2: float, d: float) -> PairCoefficients:
        contact = R_1 + R_2
        dc = max(d, contact)
        r6 = R_1**3 * R_2**3
        alpha_1 = 2.0 * math.pi * rho * R_1**3 * r6 / dc**6  # (2/3) pi rho R^3 x 3 r6 / d^6
        alpha_2 = 2.0 * math.pi * rho * R_2**3 * r6 / dc**6
        n_x = 2.0 * math.pi * rho * r6 / dc**3
        k = self.transverse
        value = np.array([alpha_1, alpha_2, -n_x, k * alpha_1, k * alpha_2, 0.5 * n_x])
        powers = np.array([6.0, 6.0, 3.0, 6.0, 6.0, 3.0])
        slope = np.zeros(6) if d <= contact else -powers * value / d
        return PairCoefficients(value, slope)


@dataclass(frozen=True)
class Exact:
    """The converged coefficients of :func:`hydro_plugin.exact.exact_pair_blocks` (the table of
    direct multipole solves, built once per radius ratio on first use, about 1.5 s)."""

    name: str = "exact"

    def at(self, rho: float, R_1: float, R_2: float, d: float) -> PairCoefficients:
        from hydro_plugin.exact import exact_pair_blocks

        phi_1, phi_2, phi_c, psi_1, psi_2, psi_c, *dv = exact_pair_blocks(rho, R_1, R_2, d)
        dphi_1, dphi_2, dphi_c, dpsi_1, dpsi_2, dpsi_c = dv
        value = np.array(
            [phi_1 + psi_1, phi_2 + psi_2, phi_c + psi_c, phi_1, phi_2, phi_c], dtype=float
        )
        slope = np.array(
            [dphi_1 + dpsi_1, dphi_2 + dpsi_2, dphi_c + dpsi_c, dphi_1, dphi_2, dphi_c],
            dtype=float,
        )
        return PairCoefficients(value, slope)


PAPER = Truncated("paper", 1.0)
LAMB = Truncated("lamb", 0.25)
EXACT = Exact()

#: The coefficient functions of each named variant.
BY_VARIANT: dict[str, Coefficients] = {"paper": PAPER, "lamb": LAMB, "exact": EXACT}


def coefficients_for(variant: str) -> Coefficients:
    """The coefficient functions of a named variant ('paper', 'lamb' or 'exact')."""
    try:
        return BY_VARIANT[variant]
    except KeyError:
        raise ValueError(f"variant must be one of {tuple(BY_VARIANT)}, got {variant!r}") from None
