"""The one input check of the exact solvers (multipole, close_pairs, cluster, chain): spheres
given as centres and radii."""

from __future__ import annotations

import numpy as np


def checked_spheres(centres, radii, *, touching: bool, least: int = 1) -> tuple:
    """(centres, radii) as float arrays, (N, 3) and (N,) with N >= `least`, or ValueError naming
    what is wrong: the shapes; a radius that is not a positive finite number (naming the
    sphere); a centre that is not finite; two spheres that overlap (naming them). With
    `touching`, spheres that touch (to 1e-12 of R_i + R_j) pass, for the solvers whose
    fixed-degree system is regular at contact; without it they are refused as well (the dense
    multipole series needs separated spheres). Distances are taken in units of the largest
    radius, so no scale underflows."""
    centres = np.asarray(centres, dtype=float)
    radii = np.asarray(radii, dtype=float)
    if centres.ndim != 2 or centres.shape[1] != 3 or radii.shape != (len(centres),) or (
        len(radii) < least
    ):
        raise ValueError(f"centres must be (N, 3) and radii (N,), N >= {least}, got "
                         f"{centres.shape} and {radii.shape}")  # fmt: skip
    for k, R in enumerate(radii):
        if not 0.0 < R < np.inf:
            raise ValueError(f"sphere {k}: radius {R} is not a positive finite number")
    if not np.all(np.isfinite(centres)):
        raise ValueError("centres must be finite")
    ell = float(np.max(radii))
    for i in range(len(radii)):
        for j in range(i + 1, len(radii)):
            d = float(np.linalg.norm((centres[j] - centres[i]) / ell))
            reach = (radii[i] + radii[j]) / ell
            if touching and d < reach * (1.0 - 1e-12):
                raise ValueError(f"spheres {i} and {j} overlap by {1.0 - d / reach:.3g} of "
                                 f"R_{i} + R_{j} (centre distance {d * ell:.17g}, R_{i} + R_{j} "
                                 f"= {reach * ell:.17g})")  # fmt: skip
            if not touching and not d > reach:
                raise ValueError(f"spheres {i} and {j} touch or overlap (centre distance "
                                 f"{d * ell:.17g}, R_{i} + R_{j} = {reach * ell:.17g}); the "
                                 f"multipole solver needs separated spheres")  # fmt: skip
    return centres, radii
