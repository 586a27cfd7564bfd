"""The paper's averaged model: fast kinematic oscillation plus slow, period-averaged drift.

Dear, Kelly and Choset approximate the motion of two coupled spheres by the sum of two responses
(Sec. II.B, Fig. 2): a fast *kinematic* oscillation of each sphere, computed as if the other were
absent (the mechanical connection of Eq. 6) or, for a passive sphere, from the linear response to
its neighbour (Sec. II.C), and a slow *dynamic* drift driven by the period-averaged hydrodynamic
force (Eq. 4 on the line, Eq. 10 across it, Eqs. 13-14 in the plane). It reads only the
parameters of a :class:`mjcf.builder.SystemConfig` and the input objects of
:mod:`comparisons.inputs`; Lamb's coefficients come from :mod:`hydro_plugin.kernel` (the one
source of the fluid physics), and :mod:`comparisons.reference` is the independent check.

Units are the caller's consistent set (the paper's are unitless): lengths in model units, time
in seconds, angles in radians, masses in the unit of ``rho R^3``, forces in mass x length / s^2.

Modules, in the direction data flows: :mod:`.rates` (period means of the commanded rates),
:mod:`.system` (the two spheres, Eq. 3/9 coefficients, the velocity Hessian), :mod:`.model`
(the interface of one averaged model), :mod:`.commanded` (both masses commanded: Eqs. 4, 6, 10,
13, 14), :mod:`.compliant` (one compliant mass: Sec. II.C, III.A) and :mod:`.integration`
(choosing the model, the slow start, DOP853 to contact). ``tests/test_averaged_*.py`` measure each
variant against the reference.
"""

from comparisons.averaged.integration import (
    INITIAL,
    SLOW_INERTIA,
    TRANSVERSE,
    AveragedSolution,
    averaged,
    slow_forces,
)
from comparisons.averaged.rates import mean_rate_product

__all__ = [
    "INITIAL",
    "SLOW_INERTIA",
    "TRANSVERSE",
    "AveragedSolution",
    "averaged",
    "mean_rate_product",
    "slow_forces",
]
