"""Physics specification of the averaged model (comparisons/averaged/): both masses
commanded along the line of centres.

Each test checks one claim of the paper against the reference (see averaged_helpers.py). The
other parts: test_averaged_planar.py (across the line, the plane), test_averaged_compliant.py
(one mass compliant).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from averaged_helpers import (
    TWO_PI,
    Wrapped,
    fig5_config,
    period_mean,
    run_reference,
    separation,
    separation_error,
)

from comparisons.averaged import averaged, mean_rate_product, slow_forces
from comparisons.inputs import Hold, Sinusoid, Switched
from comparisons.paper_inputs import fig2_inputs
from mjcf import builder

# --------------------------------------------------------------------------------------------
# Sec. II.B, Fig. 2: both masses commanded, out of phase by 11 pi / 12 -> attraction
# --------------------------------------------------------------------------------------------

FIG2_T = np.linspace(0.0, 100.0, 4001)


@pytest.fixture(scope="module")
def fig2():
    config, inputs = builder.line(), fig2_inputs()
    runs = {
        "ref": run_reference(config, inputs, FIG2_T),
        "centres": averaged(config, inputs, FIG2_T, "centres"),
        "positions": averaged(config, inputs, FIG2_T, "positions"),
        "sphere": averaged(config, inputs, FIG2_T, "centres", slow_inertia="sphere"),
        "near": averaged(config, inputs, FIG2_T, "centres", near_field=True),
    }
    return runs


def test_fig2_both_models_attract_and_touch(fig2):
    ref, av = fig2["ref"], fig2["centres"]
    assert av.model == "line" and av.p.shape == (av.t.size, 2, 1)
    # [x1' x2'] = a1 a2 cos(11 pi / 12) / 2 < 0: Eq. 4 is attractive.
    force = slow_forces(builder.line(), fig2_inputs(), [[-4.0], [4.0]])
    assert force[1, 0] < 0.0 < force[0, 0] and force[0, 0] == -force[1, 0]
    assert ref.contact_time == pytest.approx(78.47, abs=0.01)
    # measured: 76.47 ("centres"); 89.25 ("positions", the paper's "around t = 90")
    assert av.contact_time == pytest.approx(76.47, abs=0.05)
    assert fig2["positions"].contact_time == pytest.approx(89.25, abs=0.05)
    for run in (av, fig2["positions"]):
        slow = run.slow_separation
        assert np.all(np.diff(slow) <= 1e-12)  # the slow gap only closes
        assert run.t[-1] < run.contact_time and np.all(run.separation > 4.0)


def test_fig2_agreement_holds_until_the_spheres_near_contact(fig2):
    """The paper's model tracks the full equations while the spheres are far apart.

    Measured |d_hat - d_ref| (sampled every 0.025 s) against the reference's separation:
    below 0.05 until t = 21.1 (d_ref = 7.06), below 0.1 until t = 39.6 (d_ref = 6.72), below 0.2
    until t = 52.7 (d_ref = 5.99); 0.29 by t = 60 (d_ref ~ 5.55) and 0.72 just before contact.
    The averaged drift runs ~12 % fast from the start: the O(d^-7) terms the paper drops are
    21.7 / d^3 of Eq. 4 here (see the near-field test).
    """
    t, err, d_ref = separation_error(fig2["centres"], fig2["ref"])

    def horizon(limit: float) -> tuple[float, float]:
        j = int(np.argmax(err > limit))
        return t[j], d_ref[j]

    assert err[0] < 1e-12  # p_hat(0) = p(0) with the "centres" start
    t05, d05 = horizon(0.05)
    t10, d10 = horizon(0.1)
    t20, d20 = horizon(0.2)
    assert t05 > 20.0 and d05 < 7.1  # measured 21.1, 7.06
    assert t10 > 38.0 and d10 < 6.8  # measured 39.6, 6.72
    assert t20 > 51.0 and d20 < 6.1  # measured 52.7, 5.99
    assert 0.5 < err.max() < 0.8  # measured 0.72: it does not hold through contact
    # The drift rate: period means of the gap closure at t = 40 agree within 15 % (11.6 %).
    ref_t, d_full = fig2["ref"].t, separation(fig2["ref"].p)
    drop_ref = period_mean(ref_t, d_full, TWO_PI / 2, TWO_PI) - period_mean(
        ref_t, d_full, 40.0, TWO_PI
    )
    av = fig2["centres"]
    drop_av = period_mean(av.t, av.separation, TWO_PI / 2, TWO_PI) - period_mean(
        av.t, av.separation, 40.0, TWO_PI
    )
    assert 1.0 < drop_av / drop_ref < 1.15


def test_centres_start_matches_the_reference_better_than_positions(fig2):
    """The reference's zero-momentum start oscillates about p_i(0) + a_i xi_i(0), not p_i(0)."""
    ref = fig2["ref"]
    mean0 = period_mean(ref.t, separation(ref.p), TWO_PI / 2, TWO_PI)
    a = 5.0 / (5.0 + 2.0 / 3.0 * math.pi * 8.0)
    assert fig2["centres"].slow_separation[0] == pytest.approx(
        8.0 + a * (math.cos(11 * math.pi / 12) - 1)
    )
    assert mean0 == pytest.approx(7.562, abs=1e-3)  # slow start 7.548 vs 8.0
    errs = {}
    for name in ("centres", "positions"):
        t, err, _ = separation_error(fig2[name], ref)
        errs[name] = err[t <= 60.0].max()
    assert errs["centres"] < 0.3  # measured 0.289
    assert errs["positions"] > 0.6  # measured 0.669 (0.47 from the first period on)
    assert fig2["positions"].separation[0] == pytest.approx(
        8.0 + a * (1.0 - math.cos(11 * math.pi / 12))
    )


def test_slow_motion_carries_the_internal_mass(fig2):
    """The slow inertia is the sphere's total M_i + mu_i (the mass rides along on average)."""
    errs = {}
    for name in ("centres", "sphere"):
        t, err, _ = separation_error(fig2[name], fig2["ref"])
        errs[name] = err[t <= 40.0].max()
    assert errs["centres"] < 0.12  # measured 0.111
    assert errs["sphere"] > 3.0 * errs["centres"]  # measured 0.356 with M_i alone
    assert fig2["sphere"].contact_time < 66.0  # measured 64.8, reference 78.5


def test_near_field_terms_account_for_the_residual(fig2):
    """With the O(d^-7) terms (local connection, d^-6 self terms, coupled slow inertia) the
    averaged model follows the reference ten times more closely: 0.004 to t = 20, 0.021 to
    t = 60 and under 0.05 until the reference touches."""
    t, err, _ = separation_error(fig2["near"], fig2["ref"])
    assert err[t <= 20.0].max() < 0.006  # measured 0.0042
    assert err[t <= 60.0].max() < 0.025  # measured 0.0213
    assert err.max() < 0.05


# --------------------------------------------------------------------------------------------
# Sign of Eq. 4: repulsion when the phase offset is under a quarter period
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "offset, sign",
    [(0.0, 1), (math.pi / 3, 1), (0.49 * math.pi, 1), (0.51 * math.pi, -1), (math.pi, -1)],
)
def test_eq4_repels_under_a_quarter_period_and_attracts_beyond(offset, sign):
    inputs = {"xi1": Sinusoid(), "xi2": Sinusoid(phase=-offset)}
    force = slow_forces(builder.line(), inputs, [[-4.0], [4.0]])
    assert np.sign(force[1, 0]) == sign  # force on sphere 2 along e = +x


def test_repulsion_for_a_phase_offset_under_a_quarter_period_holds_throughout():
    config = builder.line()
    inputs = {"xi1": Sinusoid(), "xi2": Sinusoid(phase=-math.pi / 6)}
    t = np.linspace(0.0, 60.0, 2401)
    ref = run_reference(config, inputs, t)
    av = averaged(config, inputs, t)
    d_ref = separation(ref.p)
    assert ref.contact_time is None and av.contact_time is None
    grow_ref = period_mean(t, d_ref, 56.0, TWO_PI) - period_mean(t, d_ref, TWO_PI / 2, TWO_PI)
    grow_av = period_mean(t, av.separation, 56.0, TWO_PI) - period_mean(
        t, av.separation, TWO_PI / 2, TWO_PI
    )
    assert grow_ref > 0.9 and grow_av > 0.9  # measured 0.918 and 0.912
    assert np.abs(av.separation - d_ref).max() < 0.015  # measured 0.0097 over 60 s


# --------------------------------------------------------------------------------------------
# Far field: the slow motion vanishes as d^-4
# --------------------------------------------------------------------------------------------


def test_far_field_force_and_drift_fall_as_d_to_the_minus_four():
    config, inputs = builder.line(), fig2_inputs()
    scaled = [
        slow_forces(config, inputs, [[-d / 2], [d / 2]])[1, 0] * d**4 for d in (8, 16, 32, 64)
    ]
    assert np.allclose(scaled, scaled[0], rtol=1e-12, atol=0.0)
    # The drift over a fixed time from rest: 16 times smaller at twice the distance.
    t = np.linspace(0.0, 20.0, 201)
    drift = [
        averaged(builder.line(x0=(-d / 2, d / 2)), inputs, t, "positions").slow_separation
        for d in (20.0, 40.0)
    ]
    ratio = (drift[0][0] - drift[0][-1]) / (drift[1][0] - drift[1][-1])
    assert ratio == pytest.approx(16.0, rel=0.01)
    # The near-field corrections are O(d^-3) relative to Eq. 4: 8 times smaller at 2 d.
    rel = []
    for d in (16.0, 32.0):
        paper = slow_forces(config, inputs, [[-d / 2], [d / 2]])[1, 0]
        near = slow_forces(config, inputs, [[-d / 2], [d / 2]], near_field=True)[1, 0]
        rel.append(abs(near / paper - 1.0))
    assert rel[0] / rel[1] == pytest.approx(8.0, rel=0.05)


def test_far_field_drift_matches_the_reference():
    inputs = {"xi1": Sinusoid(), "xi2": Sinusoid(phase=-math.pi / 6)}
    config = builder.line(x0=(-8.0, 8.0))
    t = np.linspace(0.0, 40.0 * math.pi, 4001)
    ref = run_reference(config, inputs, t)
    av = averaged(config, inputs, t)
    late = t[-1] - math.pi
    d_ref = separation(ref.p)
    drift_ref = period_mean(t, d_ref, late, TWO_PI) - period_mean(t, d_ref, math.pi, TWO_PI)
    drift_av = period_mean(t, av.separation, late, TWO_PI) - period_mean(
        t, av.separation, math.pi, TWO_PI
    )
    assert drift_ref == pytest.approx(0.2884, abs=5e-4)  # repulsion at d = 16
    assert drift_av == pytest.approx(drift_ref, rel=0.01)  # measured 0.2890 (0.2 %)


# --------------------------------------------------------------------------------------------
# Averaging of the inputs
# --------------------------------------------------------------------------------------------


def test_mean_rate_products():
    a, b = Sinusoid(1.0, 2.0, 0.3), Sinusoid(0.5, 2.0, -1.1)
    expected = 0.5 * 1.0 * 0.5 * 4.0 * math.cos(0.3 + 1.1)
    assert mean_rate_product(a, b, 7.0) == pytest.approx(expected, rel=1e-14)
    numeric = mean_rate_product(Wrapped(a), b, 7.0, window=math.pi)
    assert numeric == pytest.approx(expected, rel=1e-12)
    # A negative frequency is the same motion with the phase reversed.
    assert mean_rate_product(Sinusoid(1.0, -2.0, -0.3), b, 0.0) == pytest.approx(expected)
    assert mean_rate_product(a, Hold(0.4), 1.0) == 0.0
    # A switched input is averaged piece by piece.
    switched = Switched(a, Sinusoid(1.0, 2.0, 0.3 + math.pi), 10.0)
    assert mean_rate_product(switched, b, 9.0) == pytest.approx(expected)
    assert mean_rate_product(switched, b, 11.0) == pytest.approx(-expected)
    # Unequal frequencies keep the slow beat (difference frequency) only.
    c = Sinusoid(1.0, 2.1, 0.0)
    beat = 0.5 * 2.0 * 2.1 * math.cos(-0.1 * 5.0 + 0.3)
    assert mean_rate_product(a, c, 5.0) == pytest.approx(beat, rel=1e-14)
    with pytest.raises(ValueError, match="window"):
        mean_rate_product(Wrapped(a), b, 0.0)


def test_generic_inputs_averaged_over_a_window_match_the_analytic_average():
    config = builder.line()
    t = np.linspace(0.0, 30.0, 301)
    wrapped = {k: Wrapped(v) for k, v in fig2_inputs().items()}
    analytic = averaged(config, fig2_inputs(), t)
    numeric = averaged(config, wrapped, t, window=TWO_PI)
    assert np.abs(numeric.p - analytic.p).max() < 1e-8


# --------------------------------------------------------------------------------------------
# Contact and invalid use
# --------------------------------------------------------------------------------------------


def test_invalid_use_is_rejected():
    config, inputs = builder.line(), fig2_inputs()
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="initial"):
        averaged(config, inputs, t, "middle")
    with pytest.raises(ValueError, match="no input"):
        averaged(config, {"xi1": Sinusoid()}, t)
    with pytest.raises(ValueError, match="compliant"):
        averaged(fig5_config(), {"xi1": Sinusoid(), "xi2": Sinusoid()}, t)
    with pytest.raises(ValueError, match="Sinusoid"):
        averaged(fig5_config(), {"xi1": Wrapped(Sinusoid())}, t)
    with pytest.raises(ValueError, match="increasing"):
        averaged(config, inputs, t[::-1])
    with pytest.raises(ValueError, match="near_field"):
        averaged(config, inputs, t, near_field=True, slow_inertia="sphere")
    with pytest.raises(ValueError, match="overlap"):
        averaged(config, inputs, t, p0=[[-2.0], [1.9]])
