"""Physics specification of the averaged model (comparisons/averaged/): one mass
commanded, the other compliant.

Each test checks one claim of the paper against the reference (see averaged_helpers.py). The
other parts: test_averaged_line.py (along the line), test_averaged_planar.py (across the
line, the plane).
"""

from __future__ import annotations

import numpy as np
import pytest
from averaged_helpers import (
    TWO_PI,
    fig5_config,
    period_mean,
    run_reference,
    separation,
)

from comparisons.averaged import averaged
from comparisons.averaged.compliant import passive_response
from comparisons.averaged.system import build_system
from comparisons.inputs import Sinusoid, continuous_switch
from mjcf import builder

# --------------------------------------------------------------------------------------------
# Sec. II.C: one commanded mass, one compliant (Fig. 5 parameters: mu1 = 20, mu2 = 5, k = 45)
# --------------------------------------------------------------------------------------------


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
