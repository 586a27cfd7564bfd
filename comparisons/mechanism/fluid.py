"""The fluid's kinetic energy of N spheres (Eqs. 3, 9, 12 superposed) and its Euler-Lagrange terms.

For one pair ``(i, j)`` with ``r = P_j - P_i``, ``e = r / |r|`` and ``D = max(|r|, R_i + R_j)``
(the coefficients are held at their contact values inside contact) the pair's energy is::

    T_ij = 1/2 V_i.B_ii V_i + 1/2 V_j.B_jj V_j + V_i.B_ij V_j,   B = phi I + psi e e^T,

    B_ii: phi = a_i s_y, psi = a_i (s_x - s_y),   a_i = (2/3) pi rho R_i^3,
          s_x = 3 R_i^3 R_j^3 / D^6            (Eq. 3, along e),
          s_y = s_x ("paper", Eq. 9 as printed) or (3/4) R_i^3 R_j^3 / D^6 ("lamb"),
    B_ij: phi = N_y, psi = -N_x - N_y,   N_x = 2 pi rho R_i^3 R_j^3 / D^3,  N_y = N_x / 2.

With the body-frame velocities of Eq. 11 this is Eq. 12 (``T_x`` of Eq. 3 along ``e``, ``T_y`` of
Eq. 9 across it), written frame-free. The isolated added mass ``a_i I`` (the ``1`` in ``M_i`` of
Eq. 3) is the constant diagonal ``A_0``; all pairs superpose: ``T_f = 1/2 V.(A_0 + A(P)) V``.

The Euler-Lagrange force of the fluid on the sphere centres, ``F = d/dt(dT_f/dV) - dT_f/dP``,
is ``(A_0 + A) a + w(P, V)``. :func:`_pair_functions` derives ``B`` and ``w`` of one pair with
sympy (exact derivatives, lambdified once per variant and held/apart case).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp

VARIANTS = ("paper", "lamb")


def isolated_added_mass(rho: float, R: float) -> float:
    """``(2/3) pi rho R^3``: the added mass of an isolated sphere (``M_i - m_i`` as d -> inf)."""
    return 2.0 / 3.0 * math.pi * rho * R**3


def _pair_energy(variant: str, r, vi, vj, rho, Ri, Rj, D):
    """Symbolic ``T_ij`` of the module docstring (D: the distance the coefficients see)."""
    k6 = Ri**3 * Rj**3
    ai = sp.Rational(2, 3) * sp.pi * rho * Ri**3
    aj = sp.Rational(2, 3) * sp.pi * rho * Rj**3
    s_x = 3 * k6 / D**6  # Eq. 3
    s_y = s_x if variant == "paper" else sp.Rational(3, 4) * k6 / D**6  # Eq. 9 / Lamb
    n_x = 2 * sp.pi * rho * k6 / D**3  # Eq. 3
    n_y = n_x / 2  # Eq. 9
    rr = sum(c**2 for c in r)

    def quad(phi, psi, u, w):
        """``u.(phi I + psi e e^T) w`` with ``e e^T = r r^T / |r|^2``."""
        uw = sum(a * b for a, b in zip(u, w, strict=True))
        ur = sum(a * b for a, b in zip(u, r, strict=True))
        wr = sum(a * b for a, b in zip(w, r, strict=True))
        return phi * uw + psi * ur * wr / rr

    return (
        quad(ai * s_y, ai * (s_x - s_y), vi, vi) / 2
        + quad(aj * s_y, aj * (s_x - s_y), vj, vj) / 2
        + quad(n_y, -n_x - n_y, vi, vj)
    )


@functools.cache
def _pair_functions(variant: str, held: bool) -> tuple[Callable, Callable]:
    """``(blocks, terms)`` of one pair, lambdified (math backend).

    Both take ``(r, vi, vj, rho, Ri, Rj, D)`` (three 3-sequences and four numbers; ``D`` is used
    only when ``held``, else ``D = |r|``). ``blocks`` returns the 6x6 velocity Hessian
    ``[[B_ii, B_ij], [B_ij, B_jj]]`` (row-major list of 36), ``terms`` returns ``w`` (6): the
    velocity part of ``d/dt(dT_ij/dV)`` minus ``dT_ij/dP`` for ``(P_i, P_j)``.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    r = sp.symbols("rx ry rz", real=True)
    vi = sp.symbols("vix viy viz", real=True)
    vj = sp.symbols("vjx vjy vjz", real=True)
    rho, Ri, Rj, D = sp.symbols("rho Ri Rj D", positive=True)
    dist = D if held else sp.sqrt(sum(c**2 for c in r))
    T = _pair_energy(variant, r, vi, vj, rho, Ri, Rj, dist)
    V = list(vi) + list(vj)
    p = [sp.diff(T, v) for v in V]  # dT/dV: the pair's impulse, linear in V
    H = [sp.diff(pa, v) for pa in p for v in V]
    rdot = [b - a for a, b in zip(vi, vj, strict=True)]  # d r / dt = V_j - V_i
    dT_dr = [sp.diff(T, c) for c in r]
    dT_dP = [-g for g in dT_dr] + dT_dr  # r = P_j - P_i
    w = [sum(sp.diff(pa, c) * cd for c, cd in zip(r, rdot, strict=True)) - g
         for pa, g in zip(p, dT_dP, strict=True)]  # fmt: skip
    args = [r, vi, vj, rho, Ri, Rj, D]
    blocks = sp.lambdify(args, H, modules="math", cse=True)
    terms = sp.lambdify(args, w, modules="math", cse=True)
    return blocks, terms


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(i, j) for i in range(n) for j in range(i + 1, n)]


def _pair_args(P: np.ndarray, V: np.ndarray, radii: Sequence[float], i: int, j: int, rho: float):
    r = P[j] - P[i]
    contact = radii[i] + radii[j]
    held = bool(math.sqrt(float(r @ r)) < contact)
    return held, (tuple(r), tuple(V[i]), tuple(V[j]), rho, radii[i], radii[j], contact)


def added_mass_matrix(
    P: np.ndarray, radii: Sequence[float], rho: float, variant: str
) -> np.ndarray:
    """``A_0 + A(P)`` (3N x 3N, sphere-major) for centres ``P`` (N, 3)."""
    n = len(radii)
    A = np.zeros((3 * n, 3 * n))
    for i, R in enumerate(radii):
        A[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = isolated_added_mass(rho, R) * np.eye(3)
    zero = np.zeros((n, 3))
    for i, j in _pairs(n):
        held, args = _pair_args(P, zero, radii, i, j, rho)
        B = np.array(_pair_functions(variant, held)[0](*args)).reshape(6, 6)
        idx = np.r_[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
        A[np.ix_(idx, idx)] += B
    return A


def fluid_terms(
    P: np.ndarray, V: np.ndarray, radii: Sequence[float], rho: float, variant: str
) -> tuple[np.ndarray, np.ndarray]:
    """``(A_0 + A(P), w(P, V))``: the fluid force on the centres is ``(A_0 + A) a + w``."""
    A = added_mass_matrix(P, radii, rho, variant)
    w = np.zeros(3 * len(radii))
    for i, j in _pairs(len(radii)):
        held, args = _pair_args(P, V, radii, i, j, rho)
        idx = np.r_[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
        w[idx] += _pair_functions(variant, held)[1](*args)
    return A, w
