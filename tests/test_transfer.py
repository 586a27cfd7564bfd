"""Transfer function x1' -> x2' (Sec. II.C, III.A; Figs. 3, 4, 7): MuJoCo against the reference.

Agreement numbers (issue): |H| within 1 % and phase within 0.02 rad over 0.1..10 rad/s for
line_compliant k = 5 and k = 45 (mu = 5) and perpendicular (mu = 20, k = 30), away from the zero
and the pole: frequencies with |ln(w / w_z)| < 0.02 or |ln(w / w_p)| < 0.02 (within about 2 % of
either, where the undamped |H| goes to 0 or to infinity) are left out. Phases are compared modulo
2 pi. Band edges: closed form against the numeric |phase| = pi / 2 crossings. Rollout: the period-
averaged separation drifts inward inside the attraction band and outward outside it, except just
below the band, where the self terms of Eq. 3 (transfer.mean_radial_force) already attract (slow
tests: that case, and the perpendicular drifts of both coefficient variants).
"""

from __future__ import annotations

import math

import matplotlib
import mujoco
import numpy as np
import pytest

from comparisons import transfer
from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import rollout
from hydro_plugin.state import generalized_inertia
from mjcf import builder

matplotlib.use("Agg")

W = np.geomspace(0.1, 10.0, 2001)
EXCLUDE = 0.02  # half-width of the excluded band around the zero and the pole, in ln(w)

PAPER_CASES = {
    "fig3_k5": lambda: builder.line_compliant(k=5.0),
    "fig4_k45": lambda: builder.line_compliant(k=45.0),
    "fig7_perpendicular": lambda: builder.perpendicular(),
}


def response(tf, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    return np.polyval(tf.num, s) / np.polyval(tf.den, s)


def away_from_zero_pole(config: builder.SystemConfig, w: np.ndarray) -> np.ndarray:
    wz, wp = transfer.zero_pole(config)
    return (np.abs(np.log(w / wz)) > EXCLUDE) & (np.abs(np.log(w / wp)) > EXCLUDE)


def errors(h: np.ndarray, h_ref: np.ndarray) -> tuple[float, float]:
    """Max relative magnitude error and max phase error (rad, modulo 2 pi)."""
    rel = np.abs(np.abs(h) / np.abs(h_ref) - 1.0)
    phase = np.abs(np.angle(h / h_ref))
    return float(rel.max()), float(phase.max())


# ----------------------------------------------------------------------------- agreement


@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_mujoco_matches_analytic(case: str) -> None:
    config = PAPER_CASES[case]()
    h_mj = transfer.mujoco_transfer(config)
    h_an = transfer.analytic_transfer(config)
    keep = away_from_zero_pole(config, W)
    assert keep.sum() > 0.9 * W.size
    mag_mj, ph_mj = transfer.bode(h_mj, W[keep])
    mag_an, ph_an = transfer.bode(h_an, W[keep])
    rel = float(np.abs(mag_mj / mag_an - 1.0).max())
    dphase = float(np.abs(np.angle(np.exp(1j * (ph_mj - ph_an)))).max())
    print(f"{case}: max |H| rel error {rel:.2e}, max phase error {dphase:.2e} rad")
    assert rel < 0.01
    assert dphase < 0.02
    # both are the biquadratic of Sec. II.C with the closed-form coefficients
    for tf in (h_mj, h_an):
        assert len(tf.num) == 3 and len(tf.den) == 3
    cf = transfer.closed_form_transfer(config)
    for got in (h_an, h_mj):
        np.testing.assert_allclose(got.num, cf.num, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(got.den, cf.den, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize(
    "config",
    [builder.line_compliant(k=45.0, damping=0.5), builder.perpendicular(damping=0.3)],
    ids=["line_damped", "perpendicular_damped"],
)
def test_damped_agreement_everywhere(config: builder.SystemConfig) -> None:
    h_mj = response(transfer.mujoco_transfer(config), W)
    h_an = response(transfer.analytic_transfer(config), W)
    rel, dphase = errors(h_mj, h_an)
    print(f"{config.name} damped: max |H| rel error {rel:.2e}, max phase error {dphase:.2e}")
    assert rel < 0.01 and dphase < 0.02  # no band excluded: damping keeps |H| finite and > 0


def test_damping_argument_overrides_config() -> None:
    damped = transfer.analytic_transfer(builder.line_compliant(), damping=0.5)
    same = transfer.analytic_transfer(builder.line_compliant(damping=0.5))
    np.testing.assert_allclose(damped.den, same.den, rtol=1e-12)
    undamped = transfer.mujoco_transfer(builder.line_compliant(damping=0.5), damping=0.0)
    assert undamped.den[1] == pytest.approx(0.0, abs=1e-9)


def test_servo_cancels_in_the_ratio() -> None:
    """The reduced H equals G_{x2'<-ctrl} / G_{x1'<-ctrl} of the full linearised model."""
    config = builder.line_compliant(k=45.0, damping=0.5)
    h = response(transfer.mujoco_transfer(config), W)
    ratio = transfer.mujoco_frequency_response(config, W, conversion="euler")
    assert errors(ratio, h)[0] < 1e-9 and errors(ratio, h)[1] < 1e-9
    # the discrete-time system at z = exp(j w h) agrees to O(h)
    discrete = transfer.mujoco_frequency_response(config, W, conversion="discrete")
    assert max(errors(discrete, h)) < 2e-3


def test_linearised_input_conserves_sphere_momenta() -> None:
    """At linear order each sphere's generalized momentum dL/dx_i' is conserved (no force on the
    sphere coordinates), so a servo impulse cannot change it: B must respect that, fluid
    coupling included."""
    config = builder.line_compliant()
    lin = transfer.mujoco_linearisation(config)
    model = builder.build_model(config)
    data = mujoco.MjData(model)
    inertia = generalized_inertia(model, data)
    spheres = [lin.joints.index("x1"), lin.joints.index("x2")]
    impulse = inertia[spheres] @ lin.B[lin.nv :, 0]
    scale = np.abs(inertia @ lin.B[lin.nv :, 0]).max()
    assert np.abs(impulse).max() < 1e-9 * scale
    assert abs(lin.B[lin.nv + spheres[1], 0]) > 1e-3 * scale  # the fluid moves sphere 2


# ----------------------------------------------------------------------------- attraction band


@pytest.mark.parametrize(
    ("case", "edges"),
    [
        ("fig3_k5", (1.0, 1.1393845)),
        ("fig4_k45", (3.0, 3.4181536)),
        ("fig7_perpendicular", (1.2247449, 1.8136104)),
    ],
)
def test_band_edges_closed_form_vs_numeric(case: str, edges: tuple[float, float]) -> None:
    config = PAPER_CASES[case]()
    band = transfer.attraction_band(config)
    assert band == pytest.approx(edges, rel=1e-7)
    assert band == pytest.approx(transfer.zero_pole(config), rel=1e-15)
    for tf in (transfer.analytic_transfer(config), transfer.mujoco_transfer(config)):
        crossings = transfer.quarter_period_crossings(tf)
        assert crossings == pytest.approx(np.array(band), rel=1e-9)
    # inside: attraction (line: |phase| = pi; perpendicular: phase 0), outside: repulsion
    probe = np.array([0.5 * band[0], math.sqrt(band[0] * band[1]), 2.0 * band[1]])
    _, phase = transfer.bode(transfer.analytic_transfer(config), probe)
    assert list(transfer.attraction(config, phase)) == [False, True, False]


def test_paper_frequencies_fall_where_the_paper_says() -> None:
    """Fig. 5 (mu1 = 20, k = 45): 3.2 rad/s attracts, 2 rad/s repels; Fig. 8: 1.5 rad/s attracts."""
    lo, hi = transfer.attraction_band(builder.line_compliant(mu=(20.0, 5.0), k=45.0))
    assert lo < 3.2 < hi and not lo < 2.0 < hi
    lo, hi = transfer.attraction_band(builder.perpendicular())
    assert lo < 1.5 < hi


def test_damped_band_closed_form_vs_numeric() -> None:
    config = builder.line_compliant(k=45.0)
    band = transfer.attraction_band(config, damping=0.5)
    undamped = transfer.attraction_band(config)
    assert undamped[0] < band[0] < band[1] < undamped[1]  # damping narrows the band
    crossings = transfer.quarter_period_crossings(transfer.mujoco_transfer(config, damping=0.5))
    assert crossings == pytest.approx(np.array(band), rel=1e-9)
    # strong damping removes it (k = 5: beyond c = 0.60)
    assert transfer.attraction_band(builder.line_compliant(k=5.0), damping=1.0) is None
    tf = transfer.analytic_transfer(builder.line_compliant(k=5.0), damping=1.0)
    assert transfer.quarter_period_crossings(tf).size == 0


def test_damped_phase_peak_is_finite() -> None:
    config = builder.line_compliant(k=45.0)
    w = np.geomspace(0.1, 10.0, 20001)
    _, phase = transfer.bode(transfer.analytic_transfer(config, damping=0.5), w)
    assert np.abs(np.diff(phase)).max() < 0.05  # continuous: no jump of pi
    peak = int(np.argmax(np.abs(phase)))
    lo, hi = transfer.attraction_band(config, damping=0.5)
    print(f"damping 0.5: peak phase {phase[peak]:.4f} rad at {w[peak]:.4f} rad/s")
    assert math.pi / 2 < abs(phase[peak]) < math.pi - 0.05
    assert lo < w[peak] < hi
    # undamped, the phase inside the band is exactly pi
    _, phase0 = transfer.bode(transfer.analytic_transfer(config), np.array([3.2]))
    assert phase0[0] == pytest.approx(math.pi, abs=1e-12)


def test_stiffness_limits_repulsion_only() -> None:
    """k -> 0 (mass disconnected) and k -> infinity (mass rigid): phase offset -> 0 over any
    fixed frequency range, i.e. repulsion only (Sec. II.C)."""
    cf = transfer.closed_form_coefficients(builder.line_compliant())
    for k, gain in ((1e-8, cf.n / cf.M2), (1e8, cf.n / (cf.M2 + cf.mu2))):
        config = builder.line_compliant(k=k)
        mag, phase = transfer.bode(transfer.analytic_transfer(config), W)
        assert np.abs(phase).max() < 1e-12
        np.testing.assert_allclose(mag, gain, rtol=1e-4)
        lo, hi = transfer.attraction_band(config)
        assert hi < W[0] or lo > W[-1]  # the band has left the frequency range
    # damped: stiff -> phase -> 0; soft -> no band at all, phase below the lead-lag bound
    _, phase = transfer.bode(transfer.analytic_transfer(builder.line_compliant(k=1e4), 0.5), W)
    assert np.abs(phase).max() < 1e-2
    soft = builder.line_compliant(k=1e-6)
    assert transfer.attraction_band(soft, damping=0.5) is None
    _, phase = transfer.bode(transfer.analytic_transfer(soft, 0.5), np.geomspace(1e-4, 1e3, 4001))
    bound = math.asin(cf.mu2 / (2.0 * cf.M2 + cf.mu2))
    assert np.abs(phase).max() < bound + 1e-3 < math.pi / 2


# ----------------------------------------------------------------------------- rollout


def period_means(t: np.ndarray, x: np.ndarray, omega: float) -> tuple[float, float]:
    """Mean of x over the first and over the last whole input period."""
    n = int(round(2.0 * math.pi / omega / (t[1] - t[0])))
    return float(x[:n].mean()), float(x[-n:].mean())


def drift(
    config: builder.SystemConfig, joint: str, omega: float, t_end: float = 30.0
) -> tuple[float, float]:
    model = builder.build_model(config)
    run = rollout(model, {joint: Sinusoid(1.0, omega)}, t_end, sample_every=10)
    assert run.contact_time is None
    return period_means(run.t, run.separation, omega)


def test_rollout_drifts_inward_inside_the_band() -> None:
    """line_compliant (k = 45, band (3, 3.418)), Euler at h = 1e-3, xi1 = cos(w t): 2.0 rad/s
    (below, 30 s), 3.2 (inside, 20 s) and 4.5 (above, 20 s); the band decides, as Eq. 4 says."""
    config = builder.line_compliant(timestep=1e-3)
    lo, hi = transfer.attraction_band(config)
    for omega, t_end in ((2.0, 30.0), (3.2, 20.0), (4.5, 20.0)):
        start, end = drift(config, "xi1", omega, t_end)
        force = float(transfer.mean_radial_force(config, omega))
        print(f"omega {omega}: separation {start:.4f} -> {end:.4f}, mean force {force:+.2e}")
        assert abs(end - start) > 0.01
        assert (end < start) == (lo < omega < hi)
        assert np.sign(end - start) == np.sign(force)


@pytest.mark.slow
def test_self_terms_attract_just_below_the_band() -> None:
    """2.95 rad/s is outside the band (3, 3.418) but attracts: the self terms of Eq. 3
    (mean_radial_force) move the lower edge of the full dynamics' attraction to 2.77 rad/s."""
    config = builder.line_compliant(timestep=1e-3)
    lo, _ = transfer.attraction_band(config)
    assert 2.95 < lo
    start, end = drift(config, "xi1", 2.95)
    force = float(transfer.mean_radial_force(config, 2.95))
    print(f"omega 2.95: separation {start:.4f} -> {end:.4f}, mean force {force:+.2e}")
    assert force < 0 and end < start - 0.01


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["paper", "lamb"])
def test_perpendicular_rollout_drift_follows_the_mean_force(variant: str) -> None:
    """perpendicular, 30 s: in the band (1.5 rad/s) both variants attract; above it (3 rad/s)
    the "lamb" variant repels as Fig. 7 says, the "paper" one (transverse self term 4x larger)
    attracts slowly. ~5 s per rollout."""
    config = builder.perpendicular(timestep=1e-3, variant=variant)
    for omega in (1.5, 3.0):
        start, end = drift(config, "eta1", omega)
        force = float(transfer.mean_radial_force(config, omega))
        print(f"{variant} omega {omega}: separation {start:.4f} -> {end:.4f}, force {force:+.2e}")
        assert abs(end - start) > 0.002
        assert np.sign(end - start) == np.sign(force)


# ----------------------------------------------------------------------------- misc


def test_plot_bode_draws_curves_and_band() -> None:
    import matplotlib.pyplot as plt

    config = builder.line_compliant(k=45.0)
    fig, (ax_mag, ax_phase) = plt.subplots(2, 1, sharex=True)
    curves = transfer.paper_curves(config, np.geomspace(0.1, 10.0, 201))
    transfer.plot_bode(ax_mag, ax_phase, curves, band=transfer.attraction_band(config))
    assert [line.get_linestyle() for line in ax_mag.get_lines()] == ["-", "--"]
    assert ax_mag.get_xscale() == "log" and len(ax_phase.patches) == 1
    plt.close(fig)


def test_rejects_configurations_without_one_compliant_mass() -> None:
    with pytest.raises(ValueError, match="exactly one commanded"):
        transfer.analytic_transfer(builder.line())
    with pytest.raises(ValueError, match="damping"):
        transfer.mujoco_transfer(builder.line_compliant(), damping=-1.0)
