"""The collinear three-sphere swimmer (issue 10, items 6(d) and 9).

Its MJCF (the committed file is the builder's; the geometry and masses the issue states), its
swimming in MuJoCo against the independent reference's geometric phase (zero total momentum:
the displacement per stroke cycle is the zero-impulse integral of the stroke), and the
dm_control task ``swimmer3-swim`` (the scripted stroke swims forward, its mirror image back by
the same distance, the rest stroke not at all).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hydro_plugin
from comparisons.mechanism import Mechanism, examples, zero_impulse_displacement
from comparisons.scenarios import swimmer
from hydro_plugin import envs
from hydro_plugin.envs.swimmer3 import centre_x, scripted_stroke
from hydro_plugin.state import linear_momentum
from mjcf import swimmer3

# The swimmer, typed here: R = 1, rho = 1, shell masses 1, stroke 3 +- 0.5.
R, RHO, SHELL = 1.0, 1.0, 1.0
ADDED = 2.0 / 3.0 * math.pi * RHO * R**3  # isolated added mass, the d -> infinity limit of Eq. 3
SPHERE_INERTIA = SHELL + ADDED


# ------------------------------------------------------------------ MJCF
def test_shipped_xml_is_what_the_builder_writes() -> None:
    assert swimmer3.path().read_text() == swimmer3.to_xml()


def test_swimmer_parameters_and_relative_stroke_joints() -> None:
    model = swimmer3.load()
    fluid = hydro_plugin.read_fluid_model(model)
    assert fluid.rho == RHO and len(fluid.spheres) == 3
    np.testing.assert_array_equal(fluid.radii, R)
    for sphere in fluid.spheres:
        assert model.body_mass[sphere.body] == SHELL
        assert sphere.ballast == pytest.approx(ADDED, rel=1e-15)
    assert model.nbody == 1 + 3 + 3  # world, three spheres, their ballasts: no internal masses
    assert [model.joint(j).name for j in range(model.njnt)] == ["x", "d12", "d23"]
    assert np.all(model.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)
    assert np.all(model.opt.gravity == 0) and model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    # qpos of d12 / d23 is the centre distance; x is the middle sphere's world x
    data = mujoco.MjData(model)
    data.qpos[:] = [0.7, 3.3, 2.6]
    mujoco.mj_kinematics(model, data)
    x = [data.xpos[model.body(f"sphere{i}").id] for i in (1, 2, 3)]
    np.testing.assert_allclose(np.array(x), [[0.7 - 3.3, 0, 0], [0.7, 0, 0], [0.7 + 2.6, 0, 0]])


def test_servo_gains_are_physical_not_tied_to_the_timestep() -> None:
    m_s = 2.0 / 3.0 * SPHERE_INERTIA  # an end sphere against the other two
    for timestep in (5e-4, 2.5e-4, 1e-4):
        model = swimmer3.build_model(timestep=timestep, omega=150.0, damping_ratio=0.9)
        for joint in ("d12", "d23"):
            act = model.actuator(f"servo_{joint}")
            assert model.actuator_trnid[act.id, 0] == model.joint(joint).id
            assert act.gainprm[0] == pytest.approx(m_s * 150.0**2, rel=1e-12)
            assert -act.biasprm[2] == pytest.approx(2 * 0.9 * m_s * 150.0, rel=1e-12)
            np.testing.assert_array_equal(act.ctrlrange, swimmer3.SAFE_RANGE)
    assert swimmer3.SAFE_RANGE[0] > 2 * R  # a servo target never makes the spheres touch


def test_servo_stability_limit_and_the_builder_refusing_an_unstable_step() -> None:
    # Isolated equal spheres, x eliminated by zero momentum: stroke inertia M [[2/3, 1/3],
    # [1/3, 2/3]]; its mode M/3 against m_s = 2M/3 is at sqrt 2 omega with damping sqrt 2 zeta:
    # real eigenvalues -(2 +- sqrt 2) omega for zeta = 1. RK4 is stable on the real axis down
    # to the real root of z^3 + 4 z^2 + 12 z + 24; MuJoCo's Euler (damping explicit) for
    # a = Omega h < 2 / (zeta' + sqrt(1 + zeta'^2)).
    rk4_real = min(abs(r.real) for r in np.roots([1, 4, 12, 24]) if abs(r.imag) < 1e-9)
    assert swimmer3.servo_stability_limit("rk4") == pytest.approx(rk4_real / (2 + 2**0.5), 1e-9)
    euler = 2 / (2**0.5 + 3**0.5) / 2**0.5
    assert swimmer3.servo_stability_limit("euler") == pytest.approx(euler, rel=1e-9)
    with pytest.raises(ValueError, match="omega \\* timestep"):
        swimmer3.build_spec(omega=1000.0, timestep=1e-3)
    with pytest.raises(ValueError, match="rest distance"):
        swimmer3.build_spec(distance=2.0)


def test_reference_sees_the_swimmer_of_its_own_example() -> None:
    """The reference's zero-impulse displacement of the shipped MJCF equals that of the
    reference author's own three-sphere swimmer (comparisons.mechanism.examples)."""
    ours = zero_impulse_displacement(Mechanism.from_model(swimmer3.load(), swimmer.stroke()))
    model, stroke = examples.three_sphere_swimmer()
    theirs = zero_impulse_displacement(Mechanism.from_model(model, prescribed=stroke))
    assert ours == pytest.approx(theirs, rel=1e-9)


# ------------------------------------------------------------------ scenario (d) in MuJoCo
@pytest.fixture(scope="module")
def delta() -> float:
    return swimmer.reference_displacement(swimmer.stroke())


@pytest.fixture(scope="module")
def forward() -> swimmer.SwimmerRun:
    return swimmer.run_swimmer(2)


def test_zero_momentum_start() -> None:
    model = swimmer3.build_model()
    data = mujoco.MjData(model)
    inputs = swimmer.stroke()
    swimmer.zero_momentum_start(model, data, inputs)
    for joint, inp in inputs.items():
        assert data.qpos[model.joint(joint).qposadr[0]] == inp.value(0.0)
        assert data.qvel[model.joint(joint).dofadr[0]] == inp.rate(0.0)
    assert data.qvel[model.joint("x").dofadr[0]] != 0.0  # the middle sphere recoils
    np.testing.assert_allclose(linear_momentum(model, data), 0.0, atol=1e-12)


def test_displacement_per_cycle_is_the_geometric_phase(forward, delta) -> None:
    print(f"per cycle: MuJoCo {forward.per_cycle}, reference {delta:.8f}")
    assert delta > 0.0  # this stroke (d23 lagging d12) swims along +x
    np.testing.assert_allclose(forward.per_cycle, delta, rtol=swimmer.TOLERANCE)
    # after the servo's start-up, the middle sphere advances as the centre does
    assert forward.per_cycle_middle[1] == pytest.approx(forward.per_cycle[1], rel=1e-8)


def test_linear_momentum_stays_zero(forward) -> None:
    scale = SPHERE_INERTIA * 0.5 * 1.0  # M a Omega
    assert np.max(np.abs(forward.momentum)) <= swimmer.MOMENTUM_TOLERANCE * scale


def test_reversed_stroke_swims_back(delta) -> None:
    reverse = swimmer.run_swimmer(2, inputs=swimmer.stroke(reverse=True))
    np.testing.assert_allclose(reverse.per_cycle, -delta, rtol=swimmer.TOLERANCE)


def test_the_residual_is_the_servo_tracking_error(forward, delta) -> None:
    """With velocity feed-forward the stroke lags by about |d''| / omega^2: the relative error
    of the displacement per cycle falls as omega^-2 (and refining h does not change it)."""
    soft = swimmer.run_swimmer(2, omega=forward.omega / 2)
    ratio = (soft.per_cycle[1] - delta) / (forward.per_cycle[1] - delta)
    assert ratio == pytest.approx(4.0, rel=0.05)
    fine = swimmer.run_swimmer(2, steps_per_cycle=2 * swimmer.STEPS_PER_CYCLE)
    assert abs(fine.per_cycle[1] - forward.per_cycle[1]) <= 1e-3 * abs(forward.per_cycle[1] - delta)


# ------------------------------------------------------------------ the dm_control task
def _episode(policy: str, time_limit: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(times, centre x, d-min per step, control step) of one episode of `policy`."""
    env = envs.load("swimmer3-swim", {"random": 0}, {"time_limit": time_limit})
    try:
        ts = env.reset()
        dt = env.control_timestep()
        t, c, rewards = [0.0], [centre_x(env.physics)], []
        while not ts.last():
            now = float(env.physics.data.time)
            a = np.zeros(2) if policy == "zero" else scripted_stroke(now + dt / 2, policy == "rev")
            ts = env.step(a)
            rewards.append(ts.reward)
            t.append(float(env.physics.data.time))
            c.append(centre_x(env.physics))
    finally:
        env.close()
    return np.array(t), np.array(c), np.array(rewards), dt


def test_task_specs_and_initial_state() -> None:
    assert "swimmer3-swim" in envs.TASK_NAMES
    env = envs.load("swimmer3-swim", {"random": 0})
    try:
        spec = env.action_spec()
        rest, (lo, hi) = swimmer3.REST_DISTANCE, swimmer3.SAFE_RANGE
        assert spec.shape == (2,)
        np.testing.assert_array_equal(spec.minimum, lo - rest)
        np.testing.assert_array_equal(spec.maximum, hi - rest)
        obs = env.reset().observation
        assert list(obs) == ["stroke", "stroke_rates", "centre_velocity"]
        np.testing.assert_array_equal(obs["stroke"], [rest, rest])
        np.testing.assert_array_equal(obs["stroke_rates"], 0.0)
        np.testing.assert_array_equal(obs["centre_velocity"], 0.0)
        assert env.control_timestep() == pytest.approx(0.01)
        env.step(np.array([5.0, -5.0]))  # clipped to the safe range
        np.testing.assert_allclose(env.physics.data.ctrl, [hi, lo])
        for bad, message in ((np.zeros(3), r"shape \(2,\)"), ([0.0, np.nan], "finite")):
            with pytest.raises(ValueError, match=message):
                env.step(bad)
    finally:
        env.close()


def test_scripted_stroke_swims_forward_its_mirror_back_and_rest_stays(delta) -> None:
    t, c, rewards, dt = _episode("stroke", 4 * math.pi + 0.1)
    _, c_rev, rewards_rev, _ = _episode("rev", 4 * math.pi + 0.1)
    _, c_zero, rewards_zero, _ = _episode("zero", 1.0)
    print(f"mean reward: stroke {rewards.mean():.6g}, reversed {rewards_rev.mean():.6g}")
    assert rewards.mean() > 0 and rewards_rev.mean() < 0
    # the reversed loop is the mirror image x -> -x: the same swim the other way
    np.testing.assert_allclose(rewards_rev, -rewards, rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(rewards_zero, 0.0)
    np.testing.assert_array_equal(c_zero, c_zero[0])
    # the rewards are the centre's velocity averaged over each step: they sum to the distance
    assert np.sum(rewards) * dt == pytest.approx(c[-1] - c[0], rel=1e-9)
    # the second cycle (past the move onto the loop) swims the reference's geometric phase; the
    # held targets (no feed-forward) lag by 2 zeta / omega, which changes the loop by ~1/omega^2
    ends = np.interp([2 * math.pi, 4 * math.pi], t, c)
    assert ends[1] - ends[0] == pytest.approx(delta, rel=1e-3)


def test_environment_is_the_plain_mujoco_rollout() -> None:
    env = envs.load("swimmer3-swim", {"random": 0})
    model = swimmer3.load()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.8, 0.8, (50, 2))
    try:
        env.reset()
        data.qpos[:], data.qvel[:] = env.physics.data.qpos, env.physics.data.qvel
        n_sub = int(round(env.control_timestep() / model.opt.timestep))
        for action in actions:
            env.step(action)
            data.ctrl[:] = swimmer3.REST_DISTANCE + action
            mujoco.mj_step(model, data, n_sub)
            np.testing.assert_allclose(env.physics.data.qpos, data.qpos, rtol=0, atol=1e-12)
    finally:
        env.close()


def test_random_strokes_keep_the_spheres_apart() -> None:
    env = envs.load("swimmer3-swim", {"random": 0}, {"time_limit": 5.0})
    rng = np.random.default_rng(11)
    try:
        ts = env.reset()
        lowest = np.inf
        while not ts.last():
            ts = env.step(rng.choice([-0.8, 0.8], 2))  # the harshest: full jumps every step
            lowest = min(lowest, ts.observation["stroke"].min())
            assert ts.discount == 1.0  # no contact
    finally:
        env.close()
    print(f"closest centre distance under bang-bang strokes: {lowest:.4f}")
    assert 2 * R < lowest
