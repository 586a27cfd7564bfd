"""Converged ideal-flow added mass of spheres (issue 11): the paper's Lamb series, to all orders.

The paper (Sec. II, Eqs. 3 and 9) truncates Lamb's two-sphere series after the d^-6 self term and
the d^-3 coupling. This package solves the potential-flow problem itself:

- :mod:`~hydro_plugin.exact.coaxial`: two spheres of any radii, in the frame of their line of
  centres, to any degree L (contact included, by extrapolation in L): :func:`pair_excess`,
  :func:`contact_excess` (at a fixed L_max), :func:`converged_contact_excess` (L_max raised to a
  tolerance), :func:`pair_coefficients`.
- :mod:`~hydro_plugin.exact.multipole`: N spheres of any radii in general position, the full
  3N x 3N added-mass matrix A with many-body terms (T = 1/2 V.A V, isolated parts included):
  :func:`added_mass`.
- :mod:`~hydro_plugin.exact.table`: the two-sphere coefficient functions tabulated once per
  radius ratio and interpolated with their d-derivatives, in the form of
  :func:`hydro_plugin.kernel.coefficients.pair_blocks`: :func:`exact_pair_blocks`.
- :mod:`~hydro_plugin.exact.close_pairs`: N spheres down to contact, each close pair's high
  degrees eliminated exactly (the converged reference of the plugin's many-body solve there,
  while no sphere has two close neighbours): :func:`reduced_added_mass`.
- :mod:`~hydro_plugin.exact.chain`: spheres whose centres lie on one line, any number, down to
  contact (coaxial, extrapolated in L): :func:`chain_added_mass`.
- :mod:`~hydro_plugin.exact.cluster`: N spheres in general position at degrees in the hundreds
  (each pair translated along its own axis, harmonics rotated; matrix-free GMRES), down to
  contact by extrapolation in L: the reference for clusters (a sphere with several close
  neighbours): :func:`cluster_added_mass`.

Units and signs are those of :mod:`hydro_plugin.kernel.coefficients`: e points from sphere i to
sphere j, e.C.e = C_x < 0 along the line of centres (Eq. 3's -N_x) and C_y > 0 across (Eq. 9's
N_y). docs/exact.md states the method, the accuracy reached and the symmetry argument for the
vanishing of the velocity cross terms (the paper's Sec. III.B).
"""

from __future__ import annotations

from hydro_plugin.exact.chain import chain_added_mass
from hydro_plugin.exact.close_pairs import reduced_added_mass
from hydro_plugin.exact.cluster import cluster_added_mass, cluster_added_mass_at
from hydro_plugin.exact.coaxial import (
    PairExcess,
    contact_excess,
    converged_contact_excess,
    pair_excess,
)
from hydro_plugin.exact.multipole import MultipoleSolution, added_mass, added_mass_at
from hydro_plugin.exact.table import PairTable, build_table, evaluate, exact_pair_blocks


def pair_coefficients(rho: float, R_1: float, R_2: float, d: float) -> PairExcess:
    """Converged excess coefficients of a pair at centre distance d (direct solve, no table);
    held at contact for d <= R_1 + R_2, as the kernel holds every variant."""
    if d <= R_1 + R_2:
        return converged_contact_excess(R_1, R_2, rho=rho)
    return pair_excess(R_1, R_2, d, rho=rho)


__all__ = [
    "MultipoleSolution",
    "PairExcess",
    "PairTable",
    "added_mass",
    "added_mass_at",
    "build_table",
    "chain_added_mass",
    "cluster_added_mass",
    "cluster_added_mass_at",
    "contact_excess",
    "converged_contact_excess",
    "evaluate",
    "exact_pair_blocks",
    "pair_coefficients",
    "pair_excess",
    "reduced_added_mass",
]
