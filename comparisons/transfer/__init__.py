"""Transfer function from the driven sphere's velocity to the passive one's (Sec. II.C, III.A).

One internal mass is commanded (``xi1`` or ``eta1``), the other sits on a spring (Eq. 7). The
paper linearises the Euler-Lagrange equations of ``L = T_x + T_xi - V_xi`` (Eqs. 3, 5, 7; Eq. 9
for motion across the line of centres) about the initial configuration -- spheres at rest at their
positions, both masses at 0 -- into ``X' = A X + B xi1`` with ``X = (x1, x2, xi2, x1', x2',
xi2')`` and reads off the transfer function ``H(s) = X2'(s) / X1'(s)`` of Figs. 3, 4 and 7,
biquadratic with positive coefficients (Sec. II.C).

Frequencies in rad/s, phases in rad. ``phase = arg H`` is the phase *lead* of x2' over x1':
``x1' = a cos(w t)`` gives ``x2' = |H| a cos(w t + phase)``.

Three derivations, cross-checked by ``tests/test_transfer.py``:

* :func:`closed_form_transfer` (:mod:`.closed_form`) -- the formula of Eqs. 3, 5, 7, 9, with
  Lamb's coefficients from :mod:`hydro_plugin.kernel`; also the attraction band and the mean force.
* :func:`analytic_transfer` (:mod:`.analytic`) -- central differences of the independent
  reference's equations of motion (:mod:`comparisons.reference`) at the rest state.
* :func:`mujoco_transfer` (:mod:`.linearisation`) -- the compiled MJCF model with the fluid
  (its engine plugin), linearised by MuJoCo.

The last two reduce their linear dynamics to ``H`` the same way (:mod:`.reduction`).
:mod:`.roles` says which sphere is driven; :mod:`.bode` evaluates responses and quarter-period
crossings, :mod:`.plot` draws them in the style of the paper's figures.
"""

from comparisons.transfer.analytic import analytic_transfer
from comparisons.transfer.bode import bode, phase_of, quarter_period_crossings
from comparisons.transfer.closed_form import (
    ClosedForm,
    attraction,
    attraction_band,
    closed_form_coefficients,
    closed_form_transfer,
    mean_radial_force,
    zero_pole,
)
from comparisons.transfer.linearisation import (
    MujocoLinearisation,
    mujoco_frequency_response,
    mujoco_linearisation,
    mujoco_transfer,
)
from comparisons.transfer.plot import BodeCurve, paper_curves, plot_bode
from comparisons.transfer.roles import Roles, roles

__all__ = [
    "BodeCurve",
    "ClosedForm",
    "MujocoLinearisation",
    "Roles",
    "analytic_transfer",
    "attraction",
    "attraction_band",
    "bode",
    "closed_form_coefficients",
    "closed_form_transfer",
    "mujoco_frequency_response",
    "mujoco_linearisation",
    "mujoco_transfer",
    "mean_radial_force",
    "paper_curves",
    "phase_of",
    "plot_bode",
    "quarter_period_crossings",
    "roles",
    "zero_pole",
]
