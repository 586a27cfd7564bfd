"""Independent reference dynamics of two hydrodynamically coupled spheres (Dear, Kelly, Choset).

This module derives the full Euler-Lagrange equations of the paper's Lagrangian symbolically
(sympy), lambdifies them once per system *structure* and integrates them with scipy's DOP853.
It deliberately shares nothing with the MuJoCo model (``hydro_plugin``, ``mjcf``) except the
input objects of :mod:`comparisons.inputs`, so the two can be compared on identical commands.

Model (equation numbers are the paper's)
----------------------------------------
Sphere ``i`` (``i = 1, 2``) has radius ``R_i``, shell mass ``m_i`` and centre ``p_i``; the fluid
has density ``rho``. With the separation ``d`` the fluid kinetic energy along the line of
centres is (Eq. 3)::

    T_x(d, a1, a2) = 1/2 M1 a1^2 - N_x a1 a2 + 1/2 M2 a2^2,
    M_i = m_i + (2/3) pi rho R_i^3 (1 + 3 R1^3 R2^3 / d^6),   N_x = 2 pi rho R1^3 R2^3 / d^3,

and across it (Eq. 9)::

    T_y(d, b1, b2) = 1/2 M1' b1^2 + N_y b1 b2 + 1/2 M2' b2^2,   N_y = N_x / 2,

with ``M_i' = M_i`` in the default variant ``"paper"`` (as the paper states below Eq. 9) and,
in the variant ``"lamb"``, the self term ``(1 + (3/4) R1^3 R2^3 / d^6)`` instead of
``(1 + 3 R1^3 R2^3 / d^6)`` (Lamb's coefficient for transverse motion). The variant only
enters ``T_y``, so it has no effect on line systems.

Coefficient interface: the six functions of d in these energies (self excesses and coupling,
along and across) come from a :class:`~comparisons.reference.coefficients.Coefficients` object,
so any variant can be checked against the reference. ``"paper"`` and ``"lamb"`` are derived
symbolically (:mod:`.derivation`); the variant ``"exact"`` (the converged coefficients of
``hydro_plugin.exact``) and any ``ReferenceSystem(coefficients=...)`` run through the numeric
Euler-Lagrange path (:mod:`.numeric`), which reproduces the symbolic one for paper and lamb to
round-off.

* Line model (``planar=False``): ``p_i = x_i``, ``d = |x2 - x1|``, ``T = T_x(d, x1', x2')``.
* Planar model (``planar=True``): ``p_i = (x_i, y_i)``, ``d = sqrt((x2-x1)^2 + (y2-y1)^2)``,
  ``theta = atan2(y2 - y1, x2 - x1)`` (direction from sphere 1 to sphere 2), body-frame
  velocities (Eq. 11) ``xb_i' = cos(theta) x_i' + sin(theta) y_i'``,
  ``yb_i' = -sin(theta) x_i' + cos(theta) y_i'`` and (Eq. 12)
  ``T^b = T_x(d, xb1', xb2') + T_y(d, yb1', yb2')``. The derivation is done in this form.

Internal masses: sphere ``i`` carries a point mass ``mu_i`` on a slider along a fixed
*inertial* unit axis ``u_i``, displaced ``s_i`` from the sphere centre (positive along ``u_i``).
Its kinetic energy is ``1/2 mu_i |p_i' + s_i' u_i|^2`` -- Eq. 5 on the line and, written in the
body frame with ``u = (1, 0)``, exactly Eq. 15 (the body components of ``u`` are
``(cos theta, -sin theta)``); ``u = (0, 1)`` is the paper's ``eta`` of Sec. III.A. In the planar
model the term is derived in the body frame, ``1/2 mu_i ((xb_i' + s_i' ub_x)^2 +
(yb_i' + s_i' ub_y)^2)`` with ``ub = (cos th u_x + sin th u_y, -sin th u_x + cos th u_y)``.
A mass is either *commanded* (``s_i(t)`` and its derivatives are prescribed by an
:class:`~comparisons.inputs.Input` and are not state) or *compliant* (``s_i`` is a state
variable with spring potential ``V = 1/2 k_i s_i^2``, Eq. 7, and Rayleigh dissipation
``1/2 c_i s_i'^2``, i.e. the generalized force ``-c_i s_i'`` on that coordinate).

The Lagrangian is ``L = T_fluid + T_mu - V`` (Eq. 7, or Eq. 12 + Eq. 15 generalized). The free
coordinates are the sphere positions and the compliant displacements.

State layout
------------
``state = [q, q']`` with ``q = (x1, x2)`` on the line or ``(x1, y1, x2, y2)`` in the plane,
followed by the compliant displacements ``s_i`` in sphere order; ``q'`` has the same order.

Initial conditions
------------------
:func:`initial_state` starts every sphere with zero generalized momentum ``dL/dp_i' = 0``.
Far apart this is the mechanical connection of Eq. 6, so sphere ``i`` then oscillates about
``p_i(0) + a_i s_i(0) u_i`` (``a_i = mu_i / (mu_i + M_i)``), not about ``p_i(0)``
(tests/test_reference_line.py measures what that does to Fig. 2).

Units are whatever consistent set the caller uses (the paper's are unitless; its Fig. 2 uses
``rho = 1``, ``R = 2``, ``mu = 5``). Times in seconds, angles in radians.

Modules, in the direction data flows: :mod:`.coefficients` (the coefficient functions),
:mod:`.system` (the parameters and their validation),
:mod:`.derivation` (sympy: the Euler-Lagrange equations, lambdified once per structure),
:mod:`.numeric` (the same equations evaluated numerically for any coefficients),
:mod:`.equations` (their numerical evaluation and the zero-momentum start), :mod:`.integration`
(DOP853 across input switches, to contact) and :mod:`.invariants` (energy and momenta).
"""

from comparisons.reference.coefficients import (
    EXACT,
    LAMB,
    PAPER,
    Coefficients,
    PairCoefficients,
    coefficients_for,
)
from comparisons.reference.equations import Equations, initial_state
from comparisons.reference.integration import integrate
from comparisons.reference.invariants import energy, momentum, sphere_momenta
from comparisons.reference.system import (
    VARIANTS,
    InternalMass,
    ReferenceSolution,
    ReferenceSystem,
    Sphere,
)

__all__ = [
    "EXACT",
    "LAMB",
    "PAPER",
    "VARIANTS",
    "Coefficients",
    "Equations",
    "InternalMass",
    "PairCoefficients",
    "ReferenceSolution",
    "ReferenceSystem",
    "Sphere",
    "coefficients_for",
    "energy",
    "initial_state",
    "integrate",
    "momentum",
    "sphere_momenta",
]
