"""Physics specification of the averaged model (comparisons/averaged/): both masses
commanded across the line of centres and in the plane.

Each test checks one claim of the paper against the reference (see averaged_helpers.py). The
other parts: test_averaged_line.py (along the line), test_averaged_compliant.py (one mass
compliant).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from averaged_helpers import (
    TWO_PI,
    angle,
    period_mean,
    run_reference,
    separation,
)

from comparisons.averaged import averaged, slow_forces
from comparisons.inputs import Sinusoid
from comparisons.paper_inputs import fig10_inputs
from mjcf import builder

# --------------------------------------------------------------------------------------------
# Sec. III.A: Eq. 10 has the opposite sign to Eq. 4 (in-phase oscillations across the line
# of centres attract)
# --------------------------------------------------------------------------------------------


def both_commanded_perpendicular() -> builder.SystemConfig:
    """Sec. III.A geometry with both eta masses commanded (mu = 5, like Fig. 2)."""
    config = builder.perpendicular(mu=(5.0, 5.0))
    return config.with_sphere(1, mass_commanded=True, mass_k=0.0)


def test_eq10_has_the_opposite_sign_and_half_the_magnitude_of_eq4():
    across = {"eta1": Sinusoid(), "eta2": Sinusoid(phase=-math.pi / 6)}
    along = {"xi1": Sinusoid(), "xi2": Sinusoid(phase=-math.pi / 6)}
    f_across = slow_forces(both_commanded_perpendicular(), across, [[-4.0, 0.0], [4.0, 0.0]])
    f_along = slow_forces(builder.line(), along, [[-4.0], [4.0]])
    assert f_across[1, 0] / f_along[1, 0] == pytest.approx(-0.5, rel=1e-12)
    assert f_across[:, 1] == pytest.approx([0.0, 0.0], abs=1e-15)  # no force across the line


def test_in_phase_oscillation_across_the_line_attracts_like_the_reference():
    config = both_commanded_perpendicular()
    inputs = {"eta1": Sinusoid(), "eta2": Sinusoid(phase=-math.pi / 6)}
    t = np.linspace(0.0, 60.0, 1201)
    ref = run_reference(config, inputs, t)
    av = averaged(config, inputs, t)
    assert av.model == "planar"
    d_ref = separation(ref.p)
    drop_ref = period_mean(t, d_ref, TWO_PI / 2, TWO_PI) - period_mean(t, d_ref, 56.0, TWO_PI)
    assert drop_ref > 0.45  # measured 0.494: attraction
    assert np.abs(av.separation - d_ref).max() < 0.02  # measured 0.0129


# --------------------------------------------------------------------------------------------
# Sec. III.B, Fig. 10: the spiral (Eqs. 13-14 in the turning frame)
# --------------------------------------------------------------------------------------------

FIG10_T = np.linspace(0.0, 40.0, 1601)
FIG10_PERIOD = TWO_PI / 4.0


@pytest.fixture(scope="module")
def fig10():
    config, inputs = builder.planar(), fig10_inputs()
    return {
        "ref": run_reference(config, inputs, FIG10_T),
        "lagrangian": averaged(config, inputs, FIG10_T),
        "paper": averaged(config, inputs, FIG10_T, transverse="paper"),
        "near": averaged(config, inputs, FIG10_T, near_field=True),
    }


def _turn_and_closure(t, p) -> tuple[float, float]:
    """Change of the period-mean angle of the line of centres and of the separation."""
    th, d = angle(p), separation(p)
    start, end = FIG10_PERIOD / 2, t[-1] - FIG10_PERIOD / 2
    turn = period_mean(t, th, end, FIG10_PERIOD) - period_mean(t, th, start, FIG10_PERIOD)
    close = period_mean(t, d, start, FIG10_PERIOD) - period_mean(t, d, end, FIG10_PERIOD)
    return turn, close


def test_fig10_spiral_sense_and_attraction_agree_with_the_reference(fig10):
    ref, av = fig10["ref"], fig10["lagrangian"]
    assert av.model == "planar" and av.p.shape == (FIG10_T.size, 2, 2)
    turn_ref, close_ref = _turn_and_closure(ref.t, ref.p)
    turn_av, close_av = _turn_and_closure(av.t, av.p)
    # The reference turns clockwise (theta falls from 0.815 to 0.695) while closing by 0.52.
    assert turn_ref < -0.1 and close_ref > 0.4
    assert turn_av == pytest.approx(turn_ref, rel=0.02)  # measured -0.1210 vs -0.1204
    assert close_av == pytest.approx(close_ref, rel=0.1)  # measured 0.547 vs 0.519
    assert np.abs(av.p - ref.p).max() < 0.025  # measured 0.0168 over 40 s
    # Fig. 10 is symmetric under p -> -p (xi2 = -xi1): so is the averaged model.
    assert np.abs(av.p[:, 0] + av.p[:, 1]).max() < 1e-9


def test_eq14_as_printed_turns_the_line_of_centres_the_wrong_way(fig10):
    """Eq. 14's transverse forces are exactly opposite to the Lagrangian's for Fig. 10."""
    turn_ref, _ = _turn_and_closure(fig10["ref"].t, fig10["ref"].p)
    turn_paper, close_paper = _turn_and_closure(fig10["paper"].t, fig10["paper"].p)
    assert turn_paper > 0.1 and turn_ref < -0.1  # measured +0.118 vs -0.120
    assert close_paper > 0.3  # Eq. 13 still attracts
    state = [[-4.0, -4.0], [4.0, 4.0]]
    lag = slow_forces(builder.planar(), fig10_inputs(), state)
    paper = slow_forces(builder.planar(), fig10_inputs(), state, transverse="paper")
    n = np.array([-1.0, 1.0]) / math.sqrt(2.0)
    e = np.array([1.0, 1.0]) / math.sqrt(2.0)
    assert paper @ e == pytest.approx(lag @ e, rel=1e-12)  # Eq. 13 is the same
    assert paper @ n == pytest.approx(-(lag @ n), rel=1e-12)
    assert lag[0] @ n > 0.0 > lag[1] @ n  # a clockwise couple


def test_eq14_as_printed_is_not_equal_and_opposite_in_general():
    inputs = {"xi1": Sinusoid(omega=4.0), "xi2": Sinusoid(0.5, 4.0, 1.0)}
    state = [[-4.0, -4.0], [4.0, 4.0]]
    lag = slow_forces(builder.planar(), inputs, state)
    paper = slow_forces(builder.planar(), inputs, state, transverse="paper")
    assert np.abs(lag.sum(axis=0)).max() < 1e-15  # momentum conserving
    assert np.abs(paper.sum(axis=0)).max() > 1e-3 * np.abs(paper).max()


def test_fig10_near_field_model_follows_the_reference_closely(fig10):
    err = np.abs(fig10["near"].p - fig10["ref"].p).max()
    assert err < 0.003  # measured 0.0020 over 40 s
