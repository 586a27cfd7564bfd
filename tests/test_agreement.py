"""MuJoCo with the fluid plugin against the independent full-Lagrangian reference.

Numbers (issue 2): Fig. 2 max sphere-position error over [0, 60] <= 2e-4 at the default timestep
for Euler and RK4; commanded masses within 1e-4 of their inputs; total momentum drift <= 1e-4;
energy without secular drift over 100 periods of the compliant mass; Fig. 10 (planar) error
<= 1e-3 over [0, 40]. The servo gains are physical (``servo_omega``, issue 10): refining the
timestep changes the integration error only, which falls at the integrator's order (Euler 1,
RK4 4), and what is left against the reference is the servo's own tracking lag.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from comparisons import reference
from comparisons.inputs import Hold
from comparisons.mujoco_rollout import Rollout, initial_state, rollout
from comparisons.paper_inputs import fig2_inputs, fig10_inputs
from comparisons.systems import reference_positions, reference_system
from mjcf import builder

SAMPLE_DT = 0.005


def run_and_reference(
    config: builder.SystemConfig, inputs, t_end: float, sample_dt: float = SAMPLE_DT, **kw
):
    model = builder.build_model(config)
    every = max(1, int(round(sample_dt / config.timestep)))
    run = rollout(model, inputs, t_end, sample_every=every, **kw)
    sol = reference.integrate(
        reference_system(config, inputs), run.t, p0=reference_positions(config)
    )
    return run, sol


def position_error(run: Rollout, sol: reference.ReferenceSolution) -> float:
    dim = sol.p.shape[2]
    return float(np.abs(run.centres[:, :, :dim] - sol.p).max())


# rk4: 14 s, slow-selected; Euler stays default, and the main job runs Fig. 2 (test_scenarios)
@pytest.fixture(scope="module", params=["euler", pytest.param("rk4", marks=pytest.mark.slow)])
def fig2(request):
    config = builder.line(integrator=request.param)
    assert config.timestep == builder.DEFAULT_TIMESTEP
    run, sol = run_and_reference(config, fig2_inputs(), 60.0, record_invariants=True)
    return request.param, run, sol


def test_fig2_matches_the_reference(fig2) -> None:
    integrator, run, sol = fig2
    assert run.t[-1] == pytest.approx(60.0) and run.contact_time is None
    error = position_error(run, sol)
    print(f"fig2 {integrator}: max position error {error:.3g}")
    assert error <= 2e-4
    # and the physics is there to be matched: the spheres attract (Lamb, Fig. 2)
    assert run.separation[-1] < 6.0


def test_commanded_masses_follow_their_inputs(fig2) -> None:
    _, run, _ = fig2
    for k, joint in enumerate(run.commanded):
        assert np.abs(run.joint(joint) - run.ctrl_target[:, k]).max() <= 1e-4


def test_total_momentum_is_conserved(fig2) -> None:
    _, run, sol = fig2
    drift = np.abs(run.momentum - run.momentum[0]).max()
    assert drift <= 1e-4
    # the reference's own momentum agrees with MuJoCo's definition (shells + fluid + masses)
    np.testing.assert_allclose(
        run.momentum[0, 0],
        reference.momentum(reference_system(builder.line(), fig2_inputs()), sol)[0, 0],
        atol=1e-6,
    )


@pytest.mark.parametrize(
    "integrator, omega, steps, order",
    [
        # Euler with the default servo (500 rad/s, omega h = 0.5 .. 0.0625)
        pytest.param(  # 9 s, slow-selected: RK4's order below stays default
            "euler", builder.DEFAULT_SERVO_OMEGA, (1e-3, 5e-4, 2.5e-4, 1.25e-4), 1,
            marks=pytest.mark.slow,
        ),
        # RK4 from coarse steps, with a softer servo (100 rad/s, omega h = 0.4 .. 0.05): at
        # 500 rad/s, h = 4e-3 is past the servo's stability (omega h = 2 > 1.82,
        # mjcf.config.max_servo_omega_h) and RK4's order shows from omega h ~ 0.5 down
        ("rk4", 100.0, (4e-3, 2e-3, 1e-3, 5e-4), 4),
    ],
)
def test_error_falls_at_the_integrators_order(
    integrator: str, omega: float, steps, order: int
) -> None:
    """Fig. 2 over [0, 10]. The error against the reference, E(h) = x_h - x_ref, is the servo's
    tracking lag (the reference prescribes xi exactly; the lag does not depend on h, see
    test_the_error_left_is_the_servo_lag) plus the integration error ~ C h^p. Successive
    differences E(h) - E(h/2) cancel the lag and fall by 2^p per halving of h."""
    centres, errors, sol = [], [], None
    for h in steps:
        config = builder.line(integrator=integrator, timestep=h, servo_omega=omega)
        model = builder.build_model(config)
        run = rollout(model, fig2_inputs(), 10.0, sample_every=int(round(0.04 / h)))
        if sol is None:
            system = reference_system(config, fig2_inputs())
            sol = reference.integrate(system, run.t, p0=reference_positions(config))
        np.testing.assert_allclose(run.t, sol.t, rtol=0, atol=1e-9)
        centres.append(run.centres[:, :, :1])
        errors.append(position_error(run, sol))
    diffs = [float(np.abs(a - b).max()) for a, b in zip(centres, centres[1:], strict=False)]
    ratios = [a / b for a, b in zip(diffs, diffs[1:], strict=False)]
    print(
        f"{integrator}, servo {omega:g} rad/s, h {steps}: errors {[f'{e:.3e}' for e in errors]}, "
        f"differences {[f'{d:.3e}' for d in diffs]}, ratios {[f'{r:.2f}' for r in ratios]}"
    )
    assert max(errors) <= 2e-4
    assert all(abs(math.log2(r) - order) <= 0.25 for r in ratios)


def test_the_error_left_is_the_servo_lag() -> None:
    """RK4 at h = 2e-3 (its integration error is below 1e-8 here, by the test above): what is
    left against the reference is the servo's tracking lag, ~ |xi''| / omega^2 with velocity
    feed-forward (mjcf.builder.servo_ctrl), so it falls by 4 when omega doubles."""
    errors = []
    for omega in (100.0, 200.0):
        config = builder.line(integrator="rk4", timestep=2e-3, servo_omega=omega)
        run, sol = run_and_reference(config, fig2_inputs(), 10.0, sample_dt=0.04)
        errors.append(position_error(run, sol))
    print(f"servo lag, omega 100 and 200 rad/s: errors {errors}, ratio {errors[0] / errors[1]:.4f}")
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.02)


@pytest.mark.slow  # 14 s; the main job's and test_fluid_forces' conservation checks stay default
def test_energy_has_no_secular_drift() -> None:
    """No input (xi1 held), compliant mass released from 0.5: 100 periods of its oscillation."""
    config = builder.line_compliant()
    model = builder.build_model(config)
    data = mujoco.MjData(model)
    inputs = {"xi1": Hold(0.0)}
    initial_state(model, data, inputs, displaced={"xi2": 0.5})
    mu, M = 5.0, 2.0 / 3.0 * math.pi * 2.0**3
    period = 2 * math.pi / math.sqrt(45.0 / (mu * M / (mu + M)))
    every = 10
    run = rollout(
        model, inputs, 100 * period, data=data, sample_every=every, record_invariants=True
    )
    E = run.energy
    relative = np.abs(E / E[0] - 1.0)
    n10 = int(10 * period / (every * config.timestep))
    secular = abs(E[-n10:].mean() / E[:n10].mean() - 1.0)
    print(
        f"energy: max relative deviation {relative.max():.3g}, first/last 10 periods {secular:.3g}"
    )
    assert relative.max() <= 5e-3
    assert secular <= 1e-3
    # the spring really exchanges energy with the fluid and the spheres all along
    assert np.ptp(run.joint("xi2")[-n10:]) > 0.5


@pytest.mark.parametrize("integrator", ["euler", pytest.param("rk4", marks=pytest.mark.slow)])
def test_planar_fig10_matches_the_reference(integrator: str) -> None:
    config = builder.planar(integrator=integrator)
    run, sol = run_and_reference(config, fig10_inputs(), 40.0)
    error = position_error(run, sol)
    print(f"fig10 {integrator}: max position error {error:.3g}")
    assert error <= 1e-3
    # the spheres leave the diagonal: motion across the line of centres is in play (Eq. 14)
    centre_line = run.centres[-1, 1, :2] - run.centres[-1, 0, :2]
    assert abs(math.atan2(centre_line[1], centre_line[0]) - math.pi / 4) > 1e-3


def test_sampled_centres_are_those_of_the_sampled_state() -> None:
    """Rollout.centres must match qpos at the same time (MuJoCo's xpos lags a step behind)."""
    config = builder.line()
    run = rollout(builder.build_model(config), fig2_inputs(), 1.0, sample_every=7)
    np.testing.assert_array_equal(run.centres[:, 0, 0], run.joint("x1"))
    np.testing.assert_array_equal(run.centres[:, 1, 0], run.joint("x2"))
