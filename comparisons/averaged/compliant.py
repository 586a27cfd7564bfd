"""One commanded and one compliant mass (Sec. II.C along the line, Sec. III.A across it).

Fast response: the passive sphere's velocity is the steady-state linear response
``V_q = H(i w; d) V_c`` to the commanded sphere's Eq. 6 velocity ``V_c`` (complex amplitudes at
the input frequency ``w``), from the Euler-Lagrange equations of Eq. 7 linearised at the current
slow separation ``d`` (:func:`passive_response`). Both spheres' oscillations are then zero-mean,
``kin(t) = Re(X e^{i w t}) u``. Only sinusoidal, held or switched-sinusoidal commands are
supported; at a switch the steady state of the new piece is used at once (transients, including
the compliant mass's free oscillation, are not modelled, as in the paper), so near the compliant
mass's resonance, where the full system needs a few decay times to build that steady state up,
the averaged drift starts early.

Slow response: Eq. 4 (along) or Eq. 10 (across) with the fast velocities, on the inertia
``M_i + mu_i``; the slow motion is along the fixed line of centres. With a compliant mass the
paper's mean force is itself only ``O(d^-7)`` (the passive response ``H`` is ``O(N) = O(d^-3)``),
the order of the terms it drops, so there the paper's model can be off by a factor of two
(``tests/test_averaged_compliant.py``); ``near_field=True`` solves the full linearised three-body
system (both spheres and the compliant mass) and keeps the ``d^-6`` self terms and the ``A(c)``
inertia.
"""

from __future__ import annotations

import cmath

import numpy as np

from comparisons.averaged.model import Model
from comparisons.averaged.rates import harmonic
from comparisons.averaged.system import System, coefficients, frame

_ALIGN_TOL = 1e-9


class Compliant(Model):
    """One commanded, one compliant mass moving along or across the fixed line of centres."""

    def __init__(self, system, window, slow0: np.ndarray, near_field: bool, slow_inertia: str):
        super().__init__(system, window)
        c = 0 if system.spheres[0].input is not None else 1
        self.cmd, self.q = c, 1 - c
        u_c, u_q = system.spheres[c].u, system.spheres[1 - c].u
        if not np.allclose(u_c, u_q):
            raise ValueError("with a compliant mass both masses must move along the same axis")
        self.u = u_c
        _, self.e, _ = frame(slow0[1] - slow0[0])
        cos = abs(float(u_c @ self.e))
        if abs(cos - 1.0) < _ALIGN_TOL:
            self.transverse = False
        elif cos < _ALIGN_TOL:
            self.transverse = True
        else:
            raise ValueError(
                "with a compliant mass the masses must move along (Sec. II.C) or across "
                "(Sec. III.A) the line of centres"
            )
        self.name = "perpendicular" if self.transverse else "line_compliant"
        self.near_field = near_field
        sph = system.spheres
        self.inertia = np.array([s.M + s.mu if slow_inertia == "total" else s.M for s in sph])

    def separation(self, slow) -> float:
        return float((slow[1] - slow[0]) @ self.e)

    def _direction_matrices(self, d: float):
        """2x2 ``A`` and ``dA/dd`` of the sphere velocities along the mass axis (Eq. 3 or 9)."""
        co = coefficients(self.system, d)
        mu = [s.mu for s in self.system.spheres]
        if self.transverse:
            m, dm, kap, dkap = co.My, co.dMy, co.Ny, co.dNy
        else:
            m, dm, kap, dkap = co.Mx, co.dMx, -co.Nx, -co.dNx
        A = np.array([[m[0] + mu[0], kap], [kap, m[1] + mu[1]]])
        dA = np.array([[dm[0], dkap], [dkap, dm[1]]])
        return A, dA

    def fast(self, t: float, d: float) -> tuple[np.ndarray, float, float]:
        """Complex position amplitudes ``X`` (by sphere) along ``u``, ``w`` and the mean command."""
        sc = self.system.spheres[self.cmd]
        Xi, w, mean = harmonic(sc.input, t, sc.joint)
        X = np.zeros(2, complex)
        if w == 0.0:
            return X, 0.0, mean
        if not self.near_field:
            X[self.cmd] = -sc.a * Xi  # Eq. 6
            X[self.q] = passive_response(self.system, self.q, d, w, self.transverse) * X[self.cmd]
            return X, w, mean
        # Full linearised system (spheres along u and the compliant mass), s = i w:
        # s^2 (A X + mu_q S e_q + mu_c Xi e_c) = 0,  mu_q s^2 (X_q + S) + (c s + k) S = 0.
        A, _ = self._direction_matrices(d)
        sq = self.system.spheres[self.q]
        lam = 1j * w
        K = np.zeros((3, 3), complex)
        rhs = np.zeros(3, complex)
        K[:2, :2] = A
        K[self.q, 2] = sq.mu
        rhs[self.cmd] = -sc.mu * Xi
        K[2, self.q] = sq.mu * lam**2
        K[2, 2] = sq.mu * lam**2 + sq.c * lam + sq.k
        sol = np.linalg.solve(K, rhs)
        return sol[:2], w, mean

    def kinematic(self, t, slow):
        X, w, _ = self.fast(t, self.separation(slow))
        return np.outer((X * cmath.exp(1j * w * t)).real, self.u)

    def centre_offset(self, t, slow):
        # Linear momentum A q' + B s' is conserved from the zero-momentum start, so the centres
        # are p(0) + A^{-1} B (s(0) - mean s); the compliant mass starts at rest at s = 0.
        sc = self.system.spheres[self.cmd]
        _, _, mean = self.fast(t, self.separation(slow))
        ds = sc.input.value(t) - mean
        shift = np.zeros(2)
        if self.near_field:
            A, _ = self._direction_matrices(self.separation(slow))
            shift = np.linalg.solve(A, np.eye(2)[self.cmd] * sc.mu * ds)
        else:
            shift[self.cmd] = sc.a * ds
        return np.outer(shift, self.u)

    def forces(self, t, slow):
        d = self.separation(slow)
        X, w, _ = self.fast(t, d)
        S = 0.5 * w * w * np.real(np.outer(X, X.conj()))  # [v_i v_j]
        if self.near_field:
            _, dA = self._direction_matrices(d)
            along = 0.5 * float(np.sum(S * dA))
        else:
            if self.transverse:  # Eq. 10, opposite to Eq. 4
                along = -self.system.mean_force_y(d, S[0, 1])
            else:
                along = self.system.mean_force_x(d, S[0, 1])
        return np.array([-along * self.e, along * self.e])

    def accel(self, t, slow, vel):
        F = self.forces(t, slow)
        if not self.near_field:
            return F / self.inertia[:, None]
        # Slow motion along e with the Eq. 3 inertia of the spheres (masses riding along).
        d = self.separation(slow)
        co = coefficients(self.system, d)
        mu = [s.mu for s in self.system.spheres]
        A = np.array([[co.Mx[0] + mu[0], -co.Nx], [-co.Nx, co.Mx[1] + mu[1]]])
        dA = np.array([[co.dMx[0], -co.dNx], [-co.dNx, co.dMx[1]]])
        z = vel @ self.e
        ddot = z[1] - z[0]
        quad = 0.5 * z @ dA @ z
        f = np.array([-quad, quad]) + F @ self.e - ddot * dA @ z
        return np.outer(np.linalg.solve(A, f), self.e)


def passive_response(system: System, passive: int, d: float, w: float, transverse: bool):
    """Steady-state ratio ``H = V_q / V_c`` of passive to commanded sphere velocity (Sec. II.C).

    Linearising Eq. 7 (or its Eq. 9 analogue across the line) at rest at separation ``d``, with
    ``kappa = -N_x`` along the line (Eq. 3) or ``+N_y`` across it (Eq. 9), ``D = mu s^2 + c s + k``
    and the passive sphere's ``M_q(d)`` of Eq. 3 (Eq. 9 across)::

        (M_q + mu) s^2 X_q + kappa s^2 X_c + mu s^2 S = 0,   D S + mu s^2 X_q = 0
        =>  H(s) = X_q / X_c = -kappa D / (M_q mu s^2 + (M_q + mu)(c s + k)),

    the biquadratic of Sec. II.C, at ``s = i w`` (dimensionless; ``w`` in rad/s). The commanded
    sphere's motion ``X_c`` is taken as given (Eq. 6), its back-reaction neglected.
    """
    s = system.spheres[passive]
    co = coefficients(system, d)
    kappa = co.Ny if transverse else -co.Nx
    Mq = co.My[passive] if transverse else co.Mx[passive]
    lam = 1j * w
    D = s.mu * lam**2 + s.c * lam + s.k
    den = Mq * s.mu * lam**2 + (Mq + s.mu) * (s.c * lam + s.k)
    if den == 0:
        raise ValueError(f"input frequency {w!r} rad/s is at the undamped resonance of {s.joint}")
    return -kappa * D / den
