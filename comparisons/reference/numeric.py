"""Numeric Euler-Lagrange equations of the reference for any coefficient functions.

The symbolic path (:mod:`.derivation`) writes the paper's series into sympy. Here the same
Lagrangian ``L = T_fluid + T_mu - V`` (package docstring) is evaluated numerically for a
:class:`~comparisons.reference.coefficients.Coefficients` object, so coefficients known only as
numbers (``exact``) enter through their values and d-derivatives. With ``r = p_2 - p_1``,
``d = |r|``, ``e = r / d``:

    T_fluid = 1/2 sum_i (m_i + (2/3) pi rho R_i^3) |v_i|^2
              + 1/2 v_1.S_1(r) v_1 + 1/2 v_2.S_2(r) v_2 + v_1.C(r) v_2,
    B(r) = phi(d) I + psi(d) e e^T   for B = S_1, S_2, C      (Eqs. 3, 9, 12),
    T_mu = 1/2 sum_i mu_i |v_i + s_i' u_i|^2                  (Eq. 5 / Eq. 15),
    V = 1/2 sum_compliant k_i s_i^2                           (Eq. 7).

Euler-Lagrange, ``M(q) q'' = f``:

- sphere rows: ``d/dt(dL/dv_i) - dL/dp_i = 0``, where ``d/dt`` of ``B(r) z`` along ``r'`` is
  ``phi' (e.r') z + psi' (e.r') e (e.z) + psi (e' (e.z) + e (e'.z))``, ``e' = (r' - e (e.r'))/d``,
  and ``dL/dp_2 = -dL/dp_1 = grad_r T_fluid`` with ``grad_r (w.B z) = phi' e (w.z) +
  psi' e (e.w)(e.z) + psi/d ((w - e (e.w))(e.z) + (e.w)(z - e (e.z)))``; a commanded mass adds
  ``-mu_i u_i s_i''`` to the force;
- compliant rows: ``mu_i (u_i.v_i' + s_i'') = -k_i s_i - c_i s_i'`` (Rayleigh dissipation).

The functions take the symbolic path's arguments ``(X, V, S, SD, SDD, P)`` and return the same
quantities, so :class:`~comparisons.reference.equations.Equations`, the integration and the
invariants run unchanged on either path. For ``paper`` and ``lamb`` the two paths agree to
round-off (tests/test_exact_scenarios.py).
"""

from __future__ import annotations

import math

import numpy as np

from comparisons.reference.coefficients import Coefficients
from comparisons.reference.derivation import _Compiled


class _Pair:
    """One evaluation point: the parameters, the geometry and the blocks' coefficients."""

    def __init__(self, coefficients: Coefficients, dim: int, X, P) -> None:
        self.dim = dim
        rho, R1, R2, m1, m2, mu1, mu2, u1x, u1y, u2x, u2y, k1, k2, c1, c2 = P
        self.rho, self.R = rho, (R1, R2)
        self.base = tuple(m + 2.0 / 3.0 * math.pi * rho * R**3 for m, R in ((m1, R1), (m2, R2)))
        self.mu = (mu1, mu2)
        self.u = (np.array([u1x, u1y][:dim]), np.array([u2x, u2y][:dim]))
        self.k, self.c = (k1, k2), (c1, c2)
        x = np.asarray(X, dtype=float).reshape(2, dim)
        r = x[1] - x[0]
        self.d = float(np.sqrt(r @ r))
        self.e = r / self.d
        blocks = coefficients.at(rho, R1, R2, self.d).blocks()
        self.phi, self.psi, self.dphi, self.dpsi = blocks

    def apply(self, b: int, z: np.ndarray) -> np.ndarray:
        """B_b z for block b (0: S_1, 1: S_2, 2: C)."""
        e = self.e
        return self.phi[b] * z + self.psi[b] * e * (e @ z)

    def rate(self, b: int, z: np.ndarray, r_dot: np.ndarray) -> np.ndarray:
        """(dB_b/dt) z for the relative velocity r_dot."""
        e, d = self.e, self.d
        along = e @ r_dot
        e_dot = (r_dot - e * along) / d
        ez = e @ z
        return (
            self.dphi[b] * along * z
            + self.dpsi[b] * along * e * ez
            + self.psi[b] * (e_dot * ez + e * (e_dot @ z))
        )

    def gradient(self, b: int, w: np.ndarray, z: np.ndarray) -> np.ndarray:
        """grad_r (w.B_b(r) z)."""
        e, d = self.e, self.d
        ew, ez = e @ w, e @ z
        return (
            self.dphi[b] * e * (w @ z)
            + self.dpsi[b] * e * ew * ez
            + self.psi[b] / d * ((w - e * ew) * ez + ew * (z - e * ez))
        )

    def fluid_momenta(self, v: np.ndarray) -> np.ndarray:
        """dT_fluid/dv_i, shape (2, dim)."""
        return np.array(
            [
                self.base[0] * v[0] + self.apply(0, v[0]) + self.apply(2, v[1]),
                self.base[1] * v[1] + self.apply(1, v[1]) + self.apply(2, v[0]),
            ]
        )

    def fluid_energy(self, v: np.ndarray) -> float:
        return 0.5 * float(np.sum(v * self.fluid_momenta(v)))

    def mass_block(self, b: int) -> np.ndarray:
        return self.phi[b] * np.eye(self.dim) + self.psi[b] * np.outer(self.e, self.e)


def numeric_compiled(planar: bool, compliant: tuple[int, ...], coefficients: Coefficients):
    """A :class:`~comparisons.reference.derivation._Compiled` evaluating the Euler-Lagrange
    equations numerically with `coefficients` (module docstring)."""
    dim = 2 if planar else 1
    npos = 2 * dim
    nq = npos + len(compliant)
    commanded = tuple(i for i in range(2) if i not in compliant)
    sl = (slice(0, dim), slice(dim, npos))

    def split(X, V, P) -> tuple[_Pair, np.ndarray]:
        return _Pair(coefficients, dim, X, P), np.asarray(V, dtype=float).reshape(2, dim)

    def mass_and_force(X, V, S, SD, SDD, P):
        pair, v = split(X, V, P)
        M = np.zeros((nq, nq))
        for i in range(2):
            M[sl[i], sl[i]] = (pair.base[i] + pair.mu[i]) * np.eye(dim) + pair.mass_block(i)
        C = pair.mass_block(2)
        M[sl[0], sl[1]] = C
        M[sl[1], sl[0]] = C
        f = np.zeros(nq)
        r_dot = v[1] - v[0]
        g = (
            0.5 * pair.gradient(0, v[0], v[0])
            + 0.5 * pair.gradient(1, v[1], v[1])
            + pair.gradient(2, v[0], v[1])
        )
        f[sl[0]] = -g - pair.rate(0, v[0], r_dot) - pair.rate(2, v[1], r_dot)
        f[sl[1]] = g - pair.rate(1, v[1], r_dot) - pair.rate(2, v[0], r_dot)
        for i in commanded:
            f[sl[i]] -= pair.mu[i] * pair.u[i] * SDD[i]
        for j, i in enumerate(compliant):
            row = npos + j
            M[row, sl[i]] = M[sl[i], row] = pair.mu[i] * pair.u[i]
            M[row, row] = pair.mu[i]
            f[row] = -pair.k[i] * S[i] - pair.c[i] * SD[i]
        return M, f

    def gen_momentum_offset(X, V, S, SD, SDD, P):
        """dL/dq' at q' = 0: the commanded masses' rates (compliant rates are part of q')."""
        pair = _Pair(coefficients, dim, X, P)
        out = np.zeros(nq)
        for i in commanded:
            out[sl[i]] = pair.mu[i] * pair.u[i] * SD[i]
        return out

    def sphere_momenta(X, V, S, SD, SDD, P):
        pair, v = split(X, V, P)
        p = pair.fluid_momenta(v)
        for i in range(2):
            p[i] += pair.mu[i] * (v[i] + SD[i] * pair.u[i])
        return p.ravel()

    def energy(X, V, S, SD, SDD, P):
        pair, v = split(X, V, P)
        T_mu = sum(
            0.5 * pair.mu[i] * float(np.sum((v[i] + SD[i] * pair.u[i]) ** 2)) for i in range(2)
        )
        V_spring = sum(0.5 * pair.k[i] * S[i] ** 2 for i in compliant)
        return pair.fluid_energy(v) + T_mu + V_spring

    def separation(X, V, S, SD, SDD, P):
        x = np.asarray(X, dtype=float).reshape(2, dim)
        return float(np.linalg.norm(x[1] - x[0]))

    return _Compiled(
        dim=dim,
        compliant=compliant,
        mass_and_force=mass_and_force,
        gen_momentum_offset=gen_momentum_offset,
        sphere_momenta=sphere_momenta,
        energy=energy,
        separation=separation,
    )
