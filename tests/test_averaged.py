"""Physics specification of the averaged model (comparisons/averaged/).

The paper (Dear, Kelly, Choset) approximates the coupled spheres by a fast kinematic oscillation
(Eq. 6, or the Sec. II.C transfer function for a passive sphere) plus a slow drift driven by the
period-averaged force (Eq. 4 on the line, Eq. 10 across it, Eqs. 13-14 in the plane). Each test
states one claim and checks it against the independent full-Lagrangian reference
(comparisons/reference.py). Measured numbers are quoted next to each bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from comparisons.averaged import AveragedSolution, averaged, mean_rate_product, slow_forces
from comparisons.averaged.compliant import passive_response
from comparisons.averaged.system import build_system
from comparisons.inputs import Hold, Sinusoid, Switched, continuous_switch
from comparisons.paper_inputs import fig2_inputs, fig10_inputs
from comparisons.reference import ReferenceSolution, integrate
from comparisons.systems import reference_positions, reference_system
from mjcf import builder

TWO_PI = 2.0 * math.pi


def run_reference(config, inputs, t) -> ReferenceSolution:
    return integrate(reference_system(config, inputs), t, p0=reference_positions(config))


def separation(p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p[:, 1, :] - p[:, 0, :], axis=-1)


def angle(p: np.ndarray) -> np.ndarray:
    r = p[:, 1, :] - p[:, 0, :]
    return np.unwrap(np.arctan2(r[:, 1], r[:, 0]))


def period_mean(t: np.ndarray, values: np.ndarray, t_centre: float, period: float) -> float:
    window = (t >= t_centre - period / 2) & (t < t_centre + period / 2)
    return float(np.mean(values[window]))


def separation_error(av: AveragedSolution, ref: ReferenceSolution) -> tuple[np.ndarray, ...]:
    """``(t, |d_hat - d_ref|, d_ref)`` on the samples both runs have (before either contact)."""
    n = min(av.t.size, ref.t.size)
    d_ref = separation(ref.p[:n])
    return av.t[:n], np.abs(av.separation[:n] - d_ref), d_ref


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


# --------------------------------------------------------------------------------------------
# Sec. II.C: one commanded mass, one compliant (Fig. 5 parameters: mu1 = 20, mu2 = 5, k = 45)
# --------------------------------------------------------------------------------------------


def fig5_config(damping: float = 0.0) -> builder.SystemConfig:
    return builder.line_compliant(mu=(20.0, 5.0), damping=damping)


def _harmonic_fit(t, x, omega):
    """Complex amplitude X of x(t) = poly2(t) + Re(X e^{i omega t}) (least squares)."""
    basis = np.stack([np.ones_like(t), t, t**2, np.cos(omega * t), np.sin(omega * t)], axis=1)
    coef = np.linalg.lstsq(basis, x, rcond=None)[0]
    return coef[3] - 1j * coef[4]


@pytest.mark.parametrize("omega", [1.0, 2.0, 3.2])
def test_passive_sphere_response_is_the_linearised_transfer_function(omega):
    """The passive sphere's oscillation is H(i w; d) times the commanded sphere's (Sec. II.C)."""
    config = fig5_config(damping=2.0)  # the transient decays as exp(-0.26 t)
    inputs = {"xi1": Sinusoid(1.0, omega)}
    t = np.linspace(0.0, 40.0, 8001)
    ref = run_reference(config, inputs, t)
    window = t >= t[-1] - 6 * TWO_PI / omega
    tw = t[window]

    def ratio(p):
        return _harmonic_fit(tw, p[window, 1, 0], omega) / _harmonic_fit(tw, p[window, 0, 0], omega)

    ratio_ref = ratio(ref.p)
    d_ref = float(np.mean(separation(ref.p[window])))
    H = passive_response(build_system(config, inputs), 1, d_ref, omega, False)
    assert abs(H - ratio_ref) < 0.03 * abs(ratio_ref)  # measured 0.6 % to 1.7 %
    # The averaged run's passive oscillation is that response, at its own slow separation.
    av = averaged(config, inputs, t)
    assert av.model == "line_compliant"
    d_av = float(np.mean(av.slow_separation[window]))
    H_av = passive_response(build_system(config, inputs), 1, d_av, omega, False)
    assert abs(ratio(av.kinematic) - H_av) < 0.01 * abs(H_av)  # d drifts in the window


def test_compliant_sign_follows_the_transfer_function_phase():
    """Fig. 5: 3.2 rad/s (between the zero 3 and the pole 3.42 of H) attracts, 2 rad/s repels.

    The paper's Eq. 4 is only O(d^-7) here ([x1' x2'] ~ N ~ d^-3), the order of the terms it
    drops: at 2 rad/s it repels twice as fast as the reference (0.93 vs 0.49 in 60 s) while the
    near-field model is within 7 % (0.46).
    """
    t = np.linspace(0.0, 60.0, 1201)
    config = fig5_config()
    rep = {"xi1": Sinusoid(1.0, 2.0)}
    ref = run_reference(config, rep, t)
    paper = averaged(config, rep, t)
    near = averaged(config, rep, t, near_field=True)
    P = TWO_PI / 2.0

    def growth(tt, d):
        return period_mean(tt, d, 58.0, P) - period_mean(tt, d, P / 2, P)

    g_ref = growth(t, separation(ref.p))
    assert g_ref == pytest.approx(0.49, abs=0.01)
    assert growth(t, paper.separation) == pytest.approx(0.93, abs=0.02)
    assert growth(t, near.separation) == pytest.approx(g_ref, rel=0.08)
    attract = {"xi1": Sinusoid(1.0, 3.2)}
    t_short = np.linspace(0.0, 30.0, 601)
    ref = run_reference(config, attract, t_short)
    for run in (ref, averaged(config, attract, t_short)):  # closure in 30 s: 1.21 and 0.99
        d = separation(run.p)
        assert period_mean(t_short, d, 28.0, 1.96) < period_mean(t_short, d, 1.0, 1.96) - 0.4


def test_switched_frequency_attracts_then_repels():
    """Fig. 5: 3.2 rad/s, then 2 rad/s from t = 25 (position and velocity continuous)."""
    config = fig5_config()
    inputs = {"xi1": continuous_switch(Sinusoid(1.0, 3.2), 2.0, 25.0)}
    t = np.linspace(0.0, 70.0, 1401)
    runs = [run_reference(config, inputs, t), averaged(config, inputs, t)]
    runs.append(averaged(config, inputs, t, near_field=True))
    closest = []
    for run in runs:
        assert run.contact_time is None
        d = separation(run.p)
        j = int(np.argmin(d))
        closest.append(t[j])
        assert 25.0 < t[j] < 55.0 and d[-1] > d[j] + 1.0
    assert closest[1] == pytest.approx(
        closest[0], abs=4.0
    )  # measured 40.0 vs 43.1 (near field 43.1)


# --------------------------------------------------------------------------------------------
# Sec. III.A, Fig. 8: eta1 commanded at 1.5 rad/s, eta2 compliant (mu = 20, k = 30)
# --------------------------------------------------------------------------------------------


def test_fig8_small_in_phase_response_attracts():
    config = builder.perpendicular()
    inputs = {"eta1": Sinusoid(1.0, 1.5)}
    t = np.linspace(0.0, 60.0, 1201)
    ref = run_reference(config, inputs, t)
    paper = averaged(config, inputs, t)
    near = averaged(config, inputs, t, near_field=True)
    assert paper.model == "perpendicular"
    P = TWO_PI / 1.5
    drops = [
        period_mean(t, separation(r.p), P / 2, P) - period_mean(t, separation(r.p), 57.0, P)
        for r in (ref, paper, near)
    ]
    assert drops[0] == pytest.approx(0.200, abs=0.01)  # the reference attracts
    assert 0.0 < drops[1] < 0.5 * drops[0]  # measured 0.074: Eq. 10 alone is too weak
    assert drops[2] == pytest.approx(drops[0], rel=0.1)  # measured 0.209
    assert np.abs(paper.slow[:, :, 1] - paper.slow[0, :, 1]).max() == 0.0  # slow motion along x


# --------------------------------------------------------------------------------------------
# Averaging of the inputs
# --------------------------------------------------------------------------------------------


class _Wrapped:
    """A sinusoid hidden behind a generic input, so it is averaged numerically."""

    def __init__(self, inner: Sinusoid) -> None:
        self.inner = inner

    def value(self, t):
        return self.inner.value(t)

    def rate(self, t):
        return self.inner.rate(t)

    def accel(self, t):
        return self.inner.accel(t)


def test_mean_rate_products():
    a, b = Sinusoid(1.0, 2.0, 0.3), Sinusoid(0.5, 2.0, -1.1)
    expected = 0.5 * 1.0 * 0.5 * 4.0 * math.cos(0.3 + 1.1)
    assert mean_rate_product(a, b, 7.0) == pytest.approx(expected, rel=1e-14)
    numeric = mean_rate_product(_Wrapped(a), b, 7.0, window=math.pi)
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
        mean_rate_product(_Wrapped(a), b, 0.0)


def test_generic_inputs_averaged_over_a_window_match_the_analytic_average():
    config = builder.line()
    t = np.linspace(0.0, 30.0, 301)
    wrapped = {k: _Wrapped(v) for k, v in fig2_inputs().items()}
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
        averaged(fig5_config(), {"xi1": _Wrapped(Sinusoid())}, t)
    with pytest.raises(ValueError, match="increasing"):
        averaged(config, inputs, t[::-1])
    with pytest.raises(ValueError, match="near_field"):
        averaged(config, inputs, t, near_field=True, slow_inertia="sphere")
    with pytest.raises(ValueError, match="overlap"):
        averaged(config, inputs, t, p0=[[-2.0], [1.9]])
