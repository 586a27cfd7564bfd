"""Servo gains are physical parameters: the physics depends on the timestep only through
integration error (issue 10, item 4).

The commanded masses are MuJoCo position servos of natural frequency omega =
``SystemConfig.servo_omega`` (rad/s, critically damped), the same at every timestep h.
Specified here:

* Convergence. A fixed, seeded sequence of random servo targets (uniform over the joint range
  +-1.7, R = 2), each held over dm_control's control step of 0.01 s as an agent's actions are,
  drives the ``line`` model (Sec. II.B) for 5 s. As h is halved, the separation x2 - x1 at
  5 s converges: the differences between successive h shrink at the integrator's order (ratio
  2 for Euler, 16 for RK4), to one limit for both integrators. The control steps are whole
  numbers of physics steps and no constraint acts, so the motion is smooth within each step and
  the order is the integrator's own. Euler's error in the separation carries a large second-order
  part from the servo transients (each target step excites the servo at omega): its first order
  shows cleanly once omega h is a few 1e-2 or less, so Euler's ladder uses a softer servo of 100
  rad/s (omega h = 0.05 .. 0.006; the default 500 rad/s in a slow variant). A servo tied to the
  timestep (omega = 0.25 / h, the old convention) does not converge: the defect of issue 10.
* Stability. MuJoCo's Euler (semi-implicit, the servo's damping explicit) and RK4 keep an
  isolated servo stable exactly up to :func:`mjcf.config.servo_stability_limit`. The fluid
  couples the two servos (Lamb's terms, Eq. 3) and lowers the limit near contact, the more the
  heavier the internal masses; :func:`mjcf.config.max_servo_omega_h` bounds it from below for
  every separation, and :func:`mjcf.config.check_config` refuses a configuration beyond it,
  naming ``servo_omega``.
* The dm_control tasks' servos do not change with the model's timestep.
"""

from __future__ import annotations

import math
from itertools import pairwise

import mujoco
import numpy as np
import pytest

from mjcf import builder
from mjcf.config import DEFAULT_SERVO_OMEGA, max_servo_omega_h, servo_stability_limit
from mjcf.fluid import remove_fluid

CONTROL_STEP = 0.01  # dm_control's default control step (hydro_plugin.envs.base)
T_END = 5.0
ACTIONS = np.random.default_rng(20240610).uniform(-1.7, 1.7, size=(round(T_END / CONTROL_STEP), 2))
SOFT_OMEGA = 100.0  # rad/s: a softer servo for Euler's ladder (see the module docstring)

_separations: dict[tuple[str, float, float], float] = {}


def separation_at_end(integrator: str, omega: float, h: float) -> float:
    """x2 - x1 after ACTIONS (each held over CONTROL_STEP) on the line model at timestep h."""
    key = (integrator, omega, h)
    if key in _separations:
        return _separations[key]
    model = builder.build_model(builder.line(integrator=integrator, timestep=h, servo_omega=omega))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    per_action = round(CONTROL_STEP / h)
    assert per_action * h == pytest.approx(CONTROL_STEP, rel=1e-12)
    constrained = 0
    for action in ACTIONS:
        data.ctrl[:] = action
        for _ in range(per_action):
            mujoco.mj_step(model, data)
            constrained = max(constrained, data.nefc)
    assert constrained == 0, "a joint limit or contact acted: the motion is not smooth"
    x1, x2 = (data.qpos[model.joint(j).qposadr[0]] for j in ("x1", "x2"))
    _separations[key] = float(x2 - x1)
    return _separations[key]


def ladder(integrator: str, omega: float, steps) -> tuple[list[float], list[float], list[float]]:
    """Separations at each h of `steps` (halving), their successive differences, and the
    observed orders log2(diff_k / diff_{k+1})."""
    seps = [separation_at_end(integrator, omega, h) for h in steps]
    diffs = [abs(a - b) for a, b in pairwise(seps)]
    orders = [math.log2(a / b) for a, b in pairwise(diffs)]
    print(
        f"{integrator} omega {omega:g}: h {list(steps)}\n  separations {seps}\n"
        f"  differences {[f'{d:.3e}' for d in diffs]}, ratios "
        f"{[f'{a / b:.2f}' for a, b in pairwise(diffs)]}"
    )
    return seps, diffs, orders


EULER_STEPS = (5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
RK4_STEPS = (1e-3, 5e-4, 2.5e-4, 1.25e-4)


@pytest.mark.parametrize(
    "integrator, omega, steps, order",
    [
        ("euler", SOFT_OMEGA, EULER_STEPS, 1),
        ("rk4", SOFT_OMEGA, RK4_STEPS, 4),
        ("rk4", DEFAULT_SERVO_OMEGA, (5e-4, 2.5e-4, 1.25e-4, 6.25e-5), 4),
        pytest.param(
            "euler",
            DEFAULT_SERVO_OMEGA,
            (6.25e-5, 3.125e-5, 1.5625e-5, 7.8125e-6),
            1,
            marks=pytest.mark.slow,
        ),
    ],
)
def test_separation_converges_at_the_integrators_order(
    integrator: str, omega: float, steps, order: int
) -> None:
    seps, diffs, orders = ladder(integrator, omega, steps)
    assert abs(seps[-1] - 8.0) > 1.0  # the random actions do move the spheres
    assert all(b < a for a, b in pairwise(diffs))
    assert all(abs(p - order) <= 0.25 for p in orders), orders


def test_both_integrators_converge_to_the_same_separation() -> None:
    """Richardson's extrapolations of the two ladders (servo at 100 rad/s) agree to within a
    tenth of Euler's last difference (what is left of Euler's error is second order)."""
    euler, euler_diffs, _ = ladder("euler", SOFT_OMEGA, EULER_STEPS)
    rk4, _, _ = ladder("rk4", SOFT_OMEGA, RK4_STEPS)
    euler_limit = 2.0 * euler[-1] - euler[-2]
    rk4_limit = rk4[-1] + (rk4[-1] - rk4[-2]) / 15.0
    print(f"extrapolated separations: Euler {euler_limit:.6f}, RK4 {rk4_limit:.9f}")
    assert abs(euler_limit - rk4_limit) <= 0.1 * euler_diffs[-1]


def test_a_servo_tied_to_the_timestep_does_not_converge() -> None:
    """The old convention omega = 0.25 / h: refining h stiffens the servo, each target step kicks
    harder, and the separation keeps moving by O(1) instead of converging (issue 10)."""
    steps = (5e-4, 2.5e-4, 1.25e-4)
    seps = [separation_at_end("rk4", 0.25 / h, h) for h in steps]
    diffs = [abs(a - b) for a, b in pairwise(seps)]
    print(f"rk4, omega = 0.25 / h, h {steps}: separations {seps}")
    assert min(diffs) > 0.1 * seps[0]  # each halving moves the separation by over 10 %
    assert diffs[0] / diffs[1] < 2.0  # not even first order (16 with the servo fixed)


# ----------------------------------------------------------------------------- stability


def _grows(model: mujoco.MjModel, omega_h: float, omega: float, nstep: int = 1500) -> bool:
    """Whether a 1e-6 displacement of xi1 (servo targets 0) grows over `nstep` steps at
    h = omega_h / omega: the late amplitude against the one half-way (which tolerates the
    polynomial transient of a critically damped mode)."""
    model.opt.timestep = omega_h / omega  # the servo's gains stay as built
    data = mujoco.MjData(model)
    adr = model.joint("xi1").qposadr[0]
    data.qpos[adr] = 1e-6
    window = 100
    amplitude = []
    for k in range(nstep):
        mujoco.mj_step(model, data)
        x = abs(data.qpos[adr])
        if not math.isfinite(x) or x > 1e-3:
            return True
        if k >= nstep // 2 - window and k < nstep // 2 or k >= nstep - window:
            amplitude.append(x)
    return max(amplitude[window:]) > max(amplitude[:window])


def measured_limit(model: mujoco.MjModel, integrator: str, omega: float) -> float:
    """omega h at the boundary of stability, by bisection on MuJoCo's own steps."""
    model.opt.integrator = builder.INTEGRATORS[integrator]
    isolated = servo_stability_limit(integrator)
    lo, hi = 0.3 * isolated, 1.5 * isolated
    assert not _grows(model, lo, omega) and _grows(model, hi, omega)
    while hi - lo > 1e-3 * isolated:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _grows(model, mid, omega) else (mid, hi)
    return 0.5 * (lo + hi)


def _line_model(separation: float, fluid: bool, mu: float = 5.0) -> mujoco.MjModel:
    config = builder.line(mu=(mu, mu), x0=(-separation / 2, separation / 2))
    spec = builder.build_spec(config)
    if not fluid:
        remove_fluid(spec)  # the masses kept: each servo sees exactly its isolated inertia
    return spec.compile()


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_isolated_servo_is_stable_up_to_the_stated_limit(integrator: str) -> None:
    """Without the fluid each servo is the mode x'' = -omega^2 x - 2 omega x' of its reduced
    inertia: MuJoCo's steps keep it stable up to servo_stability_limit (Euler 0.83, RK4 2.79)."""
    measured = measured_limit(_line_model(8.0, fluid=False), integrator, DEFAULT_SERVO_OMEGA)
    stated = servo_stability_limit(integrator)
    print(f"{integrator}, no fluid: measured omega h limit {measured:.4f}, stated {stated:.4f}")
    assert measured == pytest.approx(stated, rel=5e-3)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("mu", [5.0, 200.0])
def test_the_bound_holds_near_contact(integrator: str, mu: float) -> None:
    """Near contact (gap 0.02, R = 2) the fluid's coupling detunes the critically damped servos
    into split modes and lowers MuJoCo's limit, the more the heavier the masses (mu = 5: the
    paper's; 200: most of the inertia in the masses). The stated bound max_servo_omega_h, which
    the configuration check enforces, stays below the measured limit, and within 15 % of it."""
    config = builder.line(mu=(mu, mu), integrator=integrator)
    allowed = max_servo_omega_h(config)
    measured = measured_limit(_line_model(4.02, fluid=True, mu=mu), integrator, DEFAULT_SERVO_OMEGA)
    isolated = servo_stability_limit(integrator)
    print(
        f"{integrator}, mu = {mu:g}, d = 4.02: measured omega h limit {measured:.4f} "
        f"({measured / isolated:.3f} of the isolated {isolated:.4f}); allowed {allowed:.4f}"
    )
    assert 0.85 * measured < allowed < measured < 0.99 * isolated


def test_an_unstable_servo_is_refused_naming_servo_omega() -> None:
    with pytest.raises(ValueError, match=r"line: servo_omega \* timestep .* under rk4"):
        builder.build_model(builder.line(integrator="rk4", timestep=4e-3))
    with pytest.raises(ValueError, match=r"servo_omega \* timestep .* under euler"):
        builder.build_model(builder.line(timestep=1.6e-3))
    # heavy masses: omega h = 1.25 is inside the isolated RK4 servo's limit (2.79), but near
    # contact the coupled servos are unstable from 1.24 on (measured above)
    with pytest.raises(ValueError, match=r"servo_omega \* timestep = 500 rad/s \* 0.0025 s"):
        builder.build_model(builder.line(mu=(200.0, 200.0), integrator="rk4", timestep=2.5e-3))
    with pytest.raises(ValueError, match="servo_omega must be positive"):
        builder.build_model(builder.line(servo_omega=0.0))
    # a softer servo makes the same steps valid; a model without servos has no such limit
    builder.build_model(builder.line(integrator="rk4", timestep=4e-3, servo_omega=100.0))
    compliant = builder.perpendicular(timestep=4e-3, integrator="rk4")
    compliant = compliant.with_sphere(0, mass_commanded=False, mass_k=30.0)
    builder.build_model(compliant)


# ----------------------------------------------------------------------------- dm_control


def test_dm_control_servos_do_not_follow_the_timestep() -> None:
    from hydro_plugin import envs

    def gains(**task_kwargs) -> tuple[float, np.ndarray, np.ndarray]:
        env = envs.load("line-attract", task_kwargs={"random": 0, **task_kwargs})
        try:
            m = env.physics.model
            return float(m.opt.timestep), m.actuator_gainprm[:, 0].copy(), -m.actuator_biasprm[:, 2]
        finally:
            env.close()

    h0, kp0, kv0 = gains()  # the shipped MJCF
    for h in (2.5e-4, 1e-3):
        h1, kp1, kv1 = gains(timestep=h)
        assert h1 == h != h0
        np.testing.assert_allclose(kp1, kp0, rtol=1e-12)
        np.testing.assert_allclose(kv1, kv0, rtol=1e-12)
    # and servo_omega is the servo's natural frequency: kp ~ omega^2, kv ~ omega
    _, kp2, kv2 = gains(servo_omega=DEFAULT_SERVO_OMEGA / 2)
    np.testing.assert_allclose(kp2, kp0 / 4, rtol=1e-12)
    np.testing.assert_allclose(kv2, kv0 / 2, rtol=1e-12)
