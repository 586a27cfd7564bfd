"""The interface of one averaged model: fast ``kinematic`` part, slow ``accel``, ``forces``.

The slow positions ``c_i`` obey ``(M_i + mu_i) c_i'' = F_i`` (or, with ``near_field=True``, the
Euler-Lagrange equations of the slow inertia ``A(c)``), ``F_i`` the period-averaged
hydrodynamic force on sphere ``i`` evaluated with the fast velocities. The inertia is the
sphere's **total** isolated inertia ``M_i + mu_i`` because the internal mass rides along with its
sphere on average: averaging ``d/dt (dL/dp_i') = dL/dp_i`` over a period, the sphere momentum
``dL/dp_i' = (M_i + mu_i) p_i' + mu_i xi_i' u_i + (coupling)`` has the slow part
``(M_i + mu_i) c_i'`` (``slow_inertia="sphere"`` uses ``M_i`` alone, for comparison only).
"""

from __future__ import annotations

import numpy as np

from comparisons.averaged.rates import mean_rate_product
from comparisons.averaged.system import System


class Model:
    """One averaged model: ``kinematic``, slow ``accel`` and the ``centres`` offset."""

    name = ""

    def __init__(self, system: System, window: float | None) -> None:
        self.system = system
        self.window = window
        self.dim = system.dim

    def kinematic(self, t: float, slow: np.ndarray) -> np.ndarray:  # (2, dim)
        raise NotImplementedError

    def accel(self, t: float, slow: np.ndarray, vel: np.ndarray) -> np.ndarray:  # (2, dim)
        raise NotImplementedError

    def forces(self, t: float, slow: np.ndarray) -> np.ndarray:  # (2, dim)
        raise NotImplementedError

    def centre_offset(self, t: float, slow: np.ndarray) -> np.ndarray:
        """``c - p`` implied by a zero-momentum start at ``t``."""
        return -self.kinematic(t, slow)

    def rate_products(self, t: float) -> np.ndarray:
        """``G[i, j] = [xi_i' xi_j']`` of the two commanded masses."""
        G = np.zeros((2, 2))
        inp = [s.input for s in self.system.spheres]
        for i in range(2):
            for j in range(i, 2):
                G[i, j] = G[j, i] = mean_rate_product(inp[i], inp[j], t, self.window)
        return G
