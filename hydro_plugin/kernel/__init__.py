"""The single physics kernel: Lamb coefficients, fluid inertia, velocity terms, coupled solve.

Plain functions compiled by numba (:mod:`hydro_plugin.kernel.jit`). The engine plugin's compute,
the Python API (:mod:`hydro_plugin.state`), the averaged model and the transfer functions all call
these; only the independent reference (:mod:`comparisons.reference`) is written apart.
"""

from hydro_plugin.kernel.coefficients import (
    EXACT,
    LAMB,
    PAPER,
    VARIANT_CODES,
    N_x,
    N_y,
    added_mass,
    effective_mass,
    longitudinal_excess,
    mean_force_x,
    mean_force_y,
    pair_blocks,
    transverse_excess,
)
from hydro_plugin.kernel.manybody import (
    manybody_scratch,
    manybody_terms,
    scratch_size,
)
from hydro_plugin.kernel.near_field import corrected_terms, degree_for_tolerance
from hydro_plugin.kernel.pairs import (
    MAX_OVERLAP_FRACTION,
    MIN_SEPARATION_FRACTION,
    deepest_overlap,
    pair_terms,
    plugin_share,
    remove_ballast,
)
from hydro_plugin.kernel.solve import (
    cholesky_backsolve,
    cholesky_factor,
    cholesky_forward,
    cholesky_solve,
    coupled_solve,
    generalized,
    generalized_of,
    jacobian_nonzeros,
    lu_backsolve,
    lu_factor,
    lu_solve,
    small_solve,
    spd3_inverse,
    velocity_product,
)
from hydro_plugin.kernel.walls import wall_manybody_terms, wall_terms

__all__ = [
    "EXACT",
    "LAMB",
    "MAX_OVERLAP_FRACTION",
    "MIN_SEPARATION_FRACTION",
    "N_x",
    "N_y",
    "PAPER",
    "VARIANT_CODES",
    "added_mass",
    "cholesky_backsolve",
    "cholesky_factor",
    "cholesky_forward",
    "cholesky_solve",
    "deepest_overlap",
    "degree_for_tolerance",
    "corrected_terms",
    "coupled_solve",
    "effective_mass",
    "generalized",
    "generalized_of",
    "jacobian_nonzeros",
    "longitudinal_excess",
    "lu_backsolve",
    "lu_factor",
    "lu_solve",
    "small_solve",
    "spd3_inverse",
    "manybody_scratch",
    "manybody_terms",
    "mean_force_x",
    "mean_force_y",
    "pair_blocks",
    "pair_terms",
    "plugin_share",
    "remove_ballast",
    "scratch_size",
    "transverse_excess",
    "velocity_product",
    "wall_manybody_terms",
    "wall_terms",
]

