"""dm_control environments of the coupled spheres (hydro_plugin.envs).

Conformance with dm_env's EnvironmentTestMixin for every task, determinism, equality with a plain
MuJoCo rollout (with dm_control's legacy stepping too), coexisting environments of different
parameters, warning-free rollouts, offscreen rendering and clear errors for bad input. The fluid
is the model's engine plugin: nothing is installed per environment.
"""

from __future__ import annotations

import math
import unittest
from pathlib import Path

import mujoco
import numpy as np
import pytest
from dm_control.rl import control
from dm_env import test_utils

import mjcf
from hydro_plugin import envs
from hydro_plugin.envs import base
from hydro_plugin.state import generalized_inertia, sphere_dofs

TASK_MODELS = {
    "line-attract": "line",
    "line-repel": "line",
    "line-hold": "line_compliant",
    "planar-rendezvous": "planar",
}


def sine_actions(env: control.Environment, n: int) -> list[np.ndarray]:
    """A deterministic action sequence that moves every commanded mass (within the spec)."""
    spec = env.action_spec()
    dt = env.control_timestep()
    phases = np.linspace(0.0, math.pi, spec.shape[0])
    return [
        np.clip(1.2 * np.sin(3.2 * dt * k + phases), spec.minimum, spec.maximum) for k in range(n)
    ]


def random_actions(env: control.Environment, n: int, seed: int) -> list[np.ndarray]:
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    return [rng.uniform(spec.minimum, spec.maximum) for _ in range(n)]


def state(physics: base.HydroPhysics) -> np.ndarray:
    return np.concatenate([physics.data.qpos, physics.data.qvel, [physics.data.time]])


# ------------------------------------------------------------------ dm_env conformance
class _Conformance(test_utils.EnvironmentTestMixin):
    task_name = ""

    def make_object_under_test(self):
        # A 0.1 s time limit (10 control steps) lets the 15-action sequence cross an episode end.
        return envs.load(self.task_name, {"random": 0}, {"time_limit": 0.1})

    def make_action_sequence(self):
        yield from random_actions(self.environment, 15, seed=1)


for _name in envs.TASK_NAMES:
    _cls = f"TestConformance_{_name.replace('-', '_')}"
    globals()[_cls] = type(_cls, (_Conformance, unittest.TestCase), {"task_name": _name})
del _name, _cls


# ------------------------------------------------------------------ registry and specs
def test_task_names_and_unknown_task():
    assert envs.TASK_NAMES == (
        "line-attract",
        "line-repel",
        "line-hold",
        "planar-rendezvous",
        "swimmer3-swim",
    )
    assert envs.ALL_TASKS == tuple(tuple(n.split("-", 1)) for n in envs.TASK_NAMES)
    with pytest.raises(ValueError, match="unknown task 'line-swim'") as err:
        envs.load("line-swim")
    for name in envs.TASK_NAMES:
        assert name in str(err.value)


@pytest.mark.parametrize("task", TASK_MODELS)  # swimmer3-swim: tests/test_swimmer3.py
def test_specs_and_initial_state(task):
    env = envs.load(task, {"random": 3})
    try:
        physics = env.physics
        model = physics.model.ptr
        spec = env.action_spec()
        joints = physics.actuated_joints()
        assert spec.shape == (model.nu,)
        np.testing.assert_array_equal(spec.minimum, model.jnt_range[joints, 0])
        np.testing.assert_array_equal(spec.maximum, model.jnt_range[joints, 1])
        assert env.control_timestep() == pytest.approx(0.01)
        assert env.physics.timestep() == pytest.approx(5e-4)

        obs = env.reset().observation
        nsphere = 2 if task.startswith("line") else 4
        assert obs["sphere_positions"].shape == (nsphere,)
        assert obs["sphere_velocities"].shape == (nsphere,)
        assert obs["separation"].shape == (1,)
        assert obs["mass_positions"].shape == (2,)
        assert obs["mass_velocities"].shape == (2,)
        assert ("separation_error" in obs) == (task == "line-hold")
        # The project's initial-state convention: masses at 0 and at rest, spheres near the
        # model positions (noise), zero generalized momentum of every sphere.
        np.testing.assert_array_equal(obs["mass_positions"], 0.0)
        np.testing.assert_array_equal(obs["mass_velocities"], 0.0)
        reference = mjcf.load(TASK_MODELS[task])
        noise = 0.25 if task == "line-hold" else 0.1
        np.testing.assert_array_less(
            np.abs(obs["sphere_positions"] - reference.qpos0[physics.sphere_joints()]), noise
        )
        inertia = generalized_inertia(model, physics.data.ptr, physics.fluid)
        momenta = (inertia @ physics.data.qvel)[sphere_dofs(model, physics.fluid)]
        np.testing.assert_allclose(momenta, 0.0, atol=1e-12)
        assert obs["separation"][0] == pytest.approx(physics.separation())
    finally:
        env.close()


def test_task_kwargs_build_model_variants():
    env = envs.load("line-hold", {"rho": 2.0, "k": 30.0, "target": 7.5, "noise": 0.0})
    try:
        assert env.physics.fluid.rho == 2.0
        assert env.physics.model.jnt_stiffness[env.physics.model.name2id("xi2", "joint")] == 30.0
        obs = env.reset().observation
        assert obs["separation"][0] == pytest.approx(8.0)
        assert obs["separation_error"][0] == pytest.approx(0.5)
    finally:
        env.close()
    env = envs.load("line-attract", {"initial_separation": 6.0, "noise": 0.0}, {"n_sub_steps": 10})
    try:
        assert env.control_timestep() == pytest.approx(5e-3)
        np.testing.assert_allclose(env.reset().observation["sphere_positions"], [-3.0, 3.0])
    finally:
        env.close()


# ------------------------------------------------------------------ physics, stepping
def test_environments_share_nothing_and_close_frees_only_their_physics():
    a, b = envs.load("line-attract", {"random": 0}), envs.load("line-attract", {"random": 0})
    shared = a.physics.copy(share_model=True)
    assert shared.model.ptr.nplugin == 1
    a.close()
    assert not hasattr(a.physics, "_data")  # freed
    a.close()  # closing twice is harmless
    b.reset()
    b.step(np.zeros(2))  # the other environment is untouched
    shared.step()
    assert np.all(np.isfinite(shared.data.qpos))
    b.close()


def test_physics_from_an_old_file_warns_and_has_the_fluid():
    legacy = Path(__file__).parent / "data" / "legacy_planar.xml"
    with pytest.warns(DeprecationWarning, match="hydro_plugin.upgrade"):
        physics = base.HydroPhysics.from_xml_path(legacy)
    assert physics.fluid.rho == 1.0 and len(physics.fluid.spheres) == 2


def test_deterministic_with_seed():
    runs = []
    for _ in range(2):
        env = envs.load("planar-rendezvous", {"random": 0})
        try:
            env.reset()
            traj = [state(env.physics)]
            for action in random_actions(env, 60, seed=5):
                env.step(action)
                traj.append(state(env.physics))
            runs.append(np.array(traj))
        finally:
            env.close()
    np.testing.assert_array_equal(runs[0], runs[1])
    other = envs.load("planar-rendezvous", {"random": 1})
    try:
        other.reset()
        assert not np.array_equal(state(other.physics), runs[0][0])
    finally:
        other.close()


def _plain_rollout(model_name, start, actions, n_sub_steps):
    """The plain MuJoCo rollout: ctrl = action held over n_sub_steps mj_step calls."""
    model = mjcf.load(model_name)
    data = mujoco.MjData(model)
    nq, nv = model.nq, model.nv
    data.qpos[:], data.qvel[:], data.time = start[:nq], start[nq : nq + nv], start[-1]
    out = []
    mujoco.mj_forward(model, data)
    lo, hi = model.jnt_range[model.actuator_trnid[:, 0]].T
    for action in actions:
        data.ctrl[:] = np.clip(action, lo, hi)
        for _ in range(n_sub_steps):
            mujoco.mj_step(model, data)
        out.append(np.concatenate([data.qpos, data.qvel, [data.time]]))
    return np.array(out)


@pytest.mark.parametrize("task", TASK_MODELS)  # swimmer3-swim: tests/test_swimmer3.py
def test_environment_matches_plain_mujoco_rollout(task):
    env = envs.load(task, {"random": 0})
    try:
        env.reset()
        start = state(env.physics)
        actions = sine_actions(env, 120)
        traj = []
        for action in actions:
            env.step(action)
            traj.append(state(env.physics))
        traj = np.array(traj)
        n_sub = int(round(env.control_timestep() / env.physics.timestep()))
    finally:
        env.close()
    plain = _plain_rollout(TASK_MODELS[task], start, actions, n_sub)
    diff = np.max(np.abs(traj - plain))
    print(f"{task}: max |env - plain MuJoCo| over 120 control steps = {diff:.3g}")
    assert diff <= 1e-9
    assert np.ptp(traj[:, 0]) > 1e-3  # the spheres did move


@pytest.mark.parametrize("task", ["line-attract", "line-hold"])
def test_legacy_stepping_gives_the_same_rollout(task):
    """dm_control's default legacy_step runs the passive stage before the action is written;
    the plugin redoes such a step, so the environment's rollout does not change."""
    runs = {}
    for legacy in (False, True):
        env = envs.load(task, {"random": 0}, {"legacy_step": legacy})
        try:
            assert env.physics.legacy_step == legacy
            env.reset()
            actions = sine_actions(env, 40)
            runs[legacy] = np.array([(env.step(a), state(env.physics))[1] for a in actions])
        finally:
            env.close()
    np.testing.assert_array_equal(runs[True], runs[False])


def test_environments_of_different_parameters_alternate():
    def make(rho):
        return envs.load("line-attract", {"rho": rho, "random": 0})

    actions = None
    solo = {}
    for rho in (1.0, 2.0):
        env = make(rho)
        try:
            env.reset()
            actions = actions or sine_actions(env, 100)
            solo[rho] = np.array([(env.step(a), state(env.physics))[1] for a in actions])
        finally:
            env.close()
    assert np.max(np.abs(solo[1.0] - solo[2.0])) > 1e-4  # the densities matter

    pair = {rho: make(rho) for rho in (1.0, 2.0)}
    try:
        for env in pair.values():
            env.reset()
        alternate = {1.0: [], 2.0: []}
        for action in actions:
            for rho, env in pair.items():
                env.step(action)
                alternate[rho].append(state(env.physics))
    finally:
        for env in pair.values():
            env.close()
    for rho in (1.0, 2.0):
        np.testing.assert_array_equal(np.array(alternate[rho]), solo[rho])


# ------------------------------------------------------------------ warning-free rollouts
def _rollout_without_warnings(task, policy, n):
    env = envs.load(task, {"random": 2})
    try:
        spec = env.action_spec()
        rng = np.random.default_rng(7)
        ts = env.reset()
        episodes = 1
        for _ in range(n):
            if ts.last():
                ts = env.reset()
                episodes += 1
            action = (
                np.zeros(spec.shape)
                if policy == "zero"
                else rng.uniform(spec.minimum, spec.maximum)
            )
            ts = env.step(action)  # dm_control raises PhysicsError on a new MuJoCo warning
            assert all(np.all(np.isfinite(v)) for v in ts.observation.values())
        warnings = np.array([w.number for w in env.physics.data.warning])
        assert not warnings.any(), warnings
        return episodes
    finally:
        env.close()


@pytest.mark.parametrize("policy", ["random", "zero"])
@pytest.mark.parametrize("task", envs.TASK_NAMES)
def test_rollouts_without_warnings_1000_steps(task, policy):
    # About 2-3 s each on this machine (20 000 physics steps with the fluid callback).
    _rollout_without_warnings(task, policy, 1000)


# ------------------------------------------------------------------ rendering
def test_render_offscreen():
    env = envs.load("planar-rendezvous", {"random": 0})
    try:
        env.reset()
        try:
            frame = env.physics.render(120, 160, camera_id="top")
        except Exception as exc:  # noqa: BLE001 (no display, no EGL/OSMesa, ...)
            pytest.skip(f"no OpenGL backend for offscreen rendering ({type(exc).__name__}: {exc})")
        assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
        assert frame.max() > frame.min()  # the spheres are in view
        env.step(np.zeros(2))
        assert env.physics.render(120, 160, camera_id="top").shape == (120, 160, 3)
    finally:
        env.close()


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(3), r"shape \(2,\)"),
        (np.zeros((1, 2)), r"shape \(2,\)"),
        (0.5, r"shape \(2,\)"),
        (np.array([0.1, np.nan]), "finite"),
        (np.array([np.inf, 0.0]), "finite"),
        ("ab", "array of 2 floats"),
    ],
)
def test_bad_actions(action, message):
    env = envs.load("line-attract", {"random": 0})
    try:
        env.reset()
        before = state(env.physics)
        with pytest.raises(ValueError, match=message):
            env.step(action)
        np.testing.assert_array_equal(state(env.physics), before)  # nothing was stepped
        env.step(np.zeros(2))  # the environment is still usable
    finally:
        env.close()


def test_out_of_range_actions_are_clipped():
    env = envs.load("line-hold", {"random": 0})
    try:
        env.reset()
        env.step(np.array([10.0]))
        assert env.physics.data.ctrl[0] == pytest.approx(env.action_spec().maximum[0])
    finally:
        env.close()


def test_bad_task_kwargs():
    with pytest.raises(ValueError, match="target"):
        envs.load("line-attract", {"target": 3.0}).reset()  # inside contact
    with pytest.raises(ValueError, match="noise"):
        envs.load("line-repel", {"noise": -1.0})
    with pytest.raises(TypeError, match="bogus"):
        envs.load("planar-rendezvous", {"bogus": 1.0})


def test_task_settings_the_task_was_not_made_for_are_refused() -> None:
    """swimmer3-swim's actions, reset and contact test are made for unit spheres at rest
    distance 3: a model built for another distance would be driven about the wrong stroke.
    line-attract started at its target would have a zero reward margin (a step function)."""
    for keyword in ({"distance": 2.5}, {"R": 1.2}):
        with pytest.raises(ValueError, match="cannot be set"):
            envs.load("swimmer3-swim", task_kwargs=keyword)
    env = envs.load("line-attract", task_kwargs={"initial_separation": 5.0})
    with pytest.raises(ValueError, match="within 0.1 of the target 5"):
        env.reset()


def test_radii_edited_between_episodes_are_followed() -> None:
    """Domain randomization edits geom_size in initialize_episode: the physics' contact test
    uses the radii as the model has them then (as the plugin's force does), not those of load;
    with the centres 3.5 apart and sphere 2 of radius 2, sphere 1 shrunk from 2 to 1 is not in
    contact, and at 1.6 it is (as the radii of load would say both times)."""
    env = envs.load("line-attract", task_kwargs={"random": 0})
    physics = env.physics
    geom = physics.model.name2id("shell1", "geom")
    adr = physics.model.jnt_qposadr[physics.sphere_joints()]
    for radius, touching in ((1.0, False), (1.6, True)):
        physics.model.geom_size[geom, 0] = radius
        physics.data.qpos[adr[0]], physics.data.qpos[adr[1]] = -1.75, 1.75
        physics.forward()
        R = physics.radii()
        assert R[0] == radius and physics.contact_distance() == pytest.approx(R[0] + R[1])
        assert physics.separation() == pytest.approx(3.5)
        assert physics.in_contact() is touching
    env.close()
