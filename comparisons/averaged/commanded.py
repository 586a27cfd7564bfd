"""Both masses commanded: the paper's model (Eqs. 4, 6, 10, 13, 14) and its near-field form.

Fast response (Eq. 6): ``x_{i,p}' = -a_i xi_i' u_i``, so sphere ``i`` oscillates as
``kin_i(t) = -a_i xi_i(t) u_i`` about its slow position (sphere ``i`` plus its mass keep their
isolated momentum centre ``p_i + a_i xi_i u_i`` fixed; that centre is the slow variable).

Forces, with ``v_i`` the fast velocities and ``[f g]`` period means:

* Line of centres (Eq. 4): on sphere 2 along ``e``, ``F_x``
  (:func:`hydro_plugin.kernel.mean_force_x`) of ``[x1' x2']`` (repulsive when positive, i.e. for
  a phase offset under a quarter period); on sphere 1 the opposite.
* Across the line of centres (Eq. 10): ``-F_y`` (:func:`hydro_plugin.kernel.mean_force_y` of
  ``[y1' y2']``) along ``e`` on sphere 2, the opposite sign to Eq. 4: oscillations in phase attract.
* Plane (Eqs. 11, 13, 14), ``transverse="lagrangian"`` (default): the exact period average of
  ``dL/dp_2`` for the coupling term ``v_1^T K(r) v_2`` of Eq. 12, ``K = n0 / d^3 (I - 3 e e^T)``
  with ``n0 = pi rho R_1^3 R_2^3``:

      F_2 = n0 / d^4 [(6 S_ee - 3 S_nn) e - 3 (S_en + S_ne) n],    F_1 = -F_2,

  with the body-frame (Eq. 11) means ``S_ee = [xb_1' xb_2']``, ``S_nn = [yb_1' yb_2']``,
  ``S_en = [xb_1' yb_2']``, ``S_ne = [yb_1' xb_2']``. The ``e`` part is Eq. 13 (Eq. 4 plus
  Eq. 10 with Eq. 10's opposite sign). ``transverse="paper"`` replaces the ``n`` part by Eq. 14
  as printed, ``F_{y,1}^b = 3 n0 / d^4 [(xb_2' - xb_1') yb_2']`` and
  ``F_{y,2}^b = 3 n0 / d^4 [(xb_2' - xb_1') yb_1']`` along ``+n``. For the Fig. 10 inputs the two
  are exactly opposite: the printed Eq. 14 turns the line of centres the other way from the full
  Lagrangian, and in general it is not equal and opposite on the two spheres (it would not
  conserve momentum). ``3 n0 / d^4`` times a mean product is the kernel's ``mean_force_y``.

``near_field=True`` adds, consistently, the ``O(d^-7)`` terms the paper drops (not in the paper;
offered to locate the residual error): the local mechanical connection ``v = -A(c)^{-1} B xi'``
with the full velocity Hessian ``A`` of Eq. 3/12 + Eq. 5/15 at the slow positions (instead of the
diagonal Eq. 6), the ``d^-6`` self terms of ``M_i(d)`` in the averaged force
``F = 1/2 [v^T dA/dc v]``, and the slow inertia ``A(c)`` (with its velocity terms
``d/dt (A c') - 1/2 c'^T dA/dc c'``) in place of ``M_i + mu_i``.
"""

from __future__ import annotations

import numpy as np

from comparisons.averaged.model import Model
from comparisons.averaged.system import frame, hessian, mass_coupling


class PaperCommanded(Model):
    """Both masses commanded: Eq. 6 fast response, Eqs. 4/10/13/14 forces, ``M_i + mu_i``."""

    def __init__(self, system, window, transverse: str, slow_inertia: str) -> None:
        super().__init__(system, window)
        self.name = "line" if system.dim == 1 else "planar"
        self.transverse = transverse
        self.inertia = np.array(
            [s.M + s.mu if slow_inertia == "total" else s.M for s in system.spheres]
        )

    def kinematic(self, t, slow):
        return np.array([-s.a * s.input.value(t) * s.u for s in self.system.spheres])

    def forces(self, t, slow):
        system = self.system
        s1, s2 = system.spheres
        G = self.rate_products(t)
        d, e, n = frame(slow[1] - slow[0])
        # Body components (Eq. 11) of the Eq. 6 velocities per unit -xi_i'.
        xb = [s.a * float(s.u @ e) for s in (s1, s2)]
        yb = [s.a * float(s.u @ n) for s in (s1, s2)] if system.dim == 2 else [0.0, 0.0]

        def mean(b1, b2, i, j):  # [b1_i' b2_j'] of body components of the fast velocities
            return b1[i] * b2[j] * G[i, j]

        # Eqs. 4, 10, 13: Eq. 10 acts opposite to Eq. 4
        along = system.mean_force_x(d, mean(xb, xb, 0, 1)) - system.mean_force_y(
            d, mean(yb, yb, 0, 1)
        )
        F = np.zeros((2, system.dim))
        F[1] += along * e
        F[0] -= along * e
        if system.dim == 2:
            if self.transverse == "lagrangian":
                across = -system.mean_force_y(d, mean(xb, yb, 0, 1) + mean(yb, xb, 0, 1))
                F[1] += across * n
                F[0] -= across * n
            else:  # Eq. 14 as printed
                F[0] += system.mean_force_y(d, mean(xb, yb, 1, 1) - mean(xb, yb, 0, 1)) * n
                F[1] += system.mean_force_y(d, mean(xb, yb, 1, 0) - mean(xb, yb, 0, 0)) * n
        return F

    def accel(self, t, slow, vel):
        return self.forces(t, slow) / self.inertia[:, None]


class NearCommanded(Model):
    """Both masses commanded, with the ``O(d^-7)`` terms (``near_field=True``)."""

    def __init__(self, system, window) -> None:
        super().__init__(system, window)
        self.name = "line" if system.dim == 1 else "planar"
        self.B = mass_coupling(system)

    def connection(self, slow):
        A, dA = hessian(self.system, slow[1] - slow[0])
        return -np.linalg.solve(A, self.B), A, dA  # v = C xi'

    def kinematic(self, t, slow):
        C, _, _ = self.connection(slow)
        xi = np.array([s.input.value(t) for s in self.system.spheres])
        return (C @ xi).reshape(2, self.dim)

    def _force(self, t, slow, C, dA):
        S = C @ self.rate_products(t) @ C.T  # [v v^T]
        F2 = np.array([0.5 * float(np.sum(S * dAc)) for dAc in dA])
        return np.array([-F2, F2])

    def forces(self, t, slow):
        C, _, dA = self.connection(slow)
        return self._force(t, slow, C, dA)

    def accel(self, t, slow, vel):
        C, A, dA = self.connection(slow)
        F = self._force(t, slow, C, dA).ravel()
        q = vel.ravel()
        rdot = vel[1] - vel[0]
        # d/dt (A c') - 1/2 c'^T dA/dc c' = F; dA/dc_2 = dA/dr = -dA/dc_1.
        quad = np.array([0.5 * q @ dAc @ q for dAc in dA])
        F = F + np.concatenate([-quad, quad])
        Adot = sum(dAc * rdot[c] for c, dAc in enumerate(dA))
        return np.linalg.solve(A, F - Adot @ q).reshape(2, self.dim)
