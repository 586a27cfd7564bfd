"""The many-body solve with each pair's exact near field, in numpy: the reference of the kernel's.

The engine plugin's many-body solve (:mod:`hydro_plugin.kernel.near_field`) adds to the
N-sphere multipole solution at degree L, for every pair, the pair's converged coefficients less
the same pair alone at degree L. This is that sum from this package's independent pieces: the
dense multipole solve (:func:`hydro_plugin.exact.multipole.added_mass_at`), the numpy coaxial
system at degree L and the converged pair by direct solve (:func:`hydro_plugin.exact.pair_excess`),
with no table and no compiled code; for separated spheres only, as the multipole solve is.
"""

from __future__ import annotations

import numpy as np

from hydro_plugin.exact import coaxial, multipole


def pair_matrix(values: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The 6 x 6 excess of a pair from (alpha_i, alpha_j, C_x, beta_i, beta_j, C_y)
    (:class:`hydro_plugin.exact.coaxial.PairExcess` order) and the unit vector e from i to j."""
    a_i, a_j, c_x, b_i, b_j, c_y = values
    along = np.outer(e, e)
    across = np.eye(3) - along
    out = np.zeros((6, 6))
    out[:3, :3] = a_i * along + b_i * across
    out[3:, 3:] = a_j * along + b_j * across
    out[:3, 3:] = out[3:, :3] = c_x * along + c_y * across
    return out


def corrected_added_mass(centres, radii, L: int, rho: float = 1.0) -> np.ndarray:
    """A (3N x 3N) of N separated spheres: the multipole solution at degree L plus, for each
    pair, its converged excess less its excess alone at degree L."""
    centres = np.asarray(centres, dtype=float)
    radii = np.asarray(radii, dtype=float)
    A = multipole.added_mass_at(centres, radii, L, rho=rho)
    n = len(radii)
    for i in range(n):
        for j in range(i + 1, n):
            r = centres[j] - centres[i]
            d = float(np.linalg.norm(r))
            R_i, R_j = float(radii[i]), float(radii[j])
            exact = coaxial.pair_excess(R_i, R_j, d, rho=rho, tol=1e-12).values()
            truncated = rho * coaxial.excess_at(L, R_i, R_j, d)
            idx = np.r_[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
            A[np.ix_(idx, idx)] += pair_matrix(exact - truncated, r / d)
    return A
