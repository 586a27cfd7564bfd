"""Installing the fluid plugin: per model, coexisting models, restoring what was there, and clear
errors for models it cannot serve."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hydro_plugin
import mjcf
from comparisons.mujoco_rollout import initial_state
from comparisons.paper_inputs import fig2_inputs
from mjcf import builder


def run(model: mujoco.MjModel, steps: int, data: mujoco.MjData | None = None) -> mujoco.MjData:
    data = data or mujoco.MjData(model)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return data


def kicked(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qvel[model.joint("x1").dofadr[0]] = 0.4
    data.qvel[model.joint("x2").dofadr[0]] = -0.3
    return data


def test_plugin_changes_the_motion_and_uninstall_restores_bare_mujoco() -> None:
    model = mjcf.load("line")
    bare = run(model, 2000, kicked(model)).qpos.copy()
    with hydro_plugin.installed(model) as plugin:
        assert plugin.active and hydro_plugin.plugin_for(model) is plugin
        fluid = run(model, 2000, kicked(model)).qpos.copy()
    assert not plugin.active and hydro_plugin.plugin_for(model) is None
    again = run(model, 2000, kicked(model)).qpos.copy()
    assert np.abs(fluid - bare).max() > 1e-4
    np.testing.assert_array_equal(again, bare)
    assert mujoco.get_mjcb_passive() is None


def test_models_with_different_parameters_coexist_in_one_process() -> None:
    heavy = builder.build_model(builder.line(rho=3.0))
    light = builder.build_model(builder.line(rho=1.0, R=(1.5, 1.8)))
    solo = {}
    for name, model in (("heavy", heavy), ("light", light)):
        with hydro_plugin.installed(model):
            solo[name] = run(model, 300, kicked(model)).qpos.copy()
    p1, p2 = hydro_plugin.install(heavy), hydro_plugin.install(light)
    try:
        d_heavy, d_light = kicked(heavy), kicked(light)
        for _ in range(300):  # alternate the two models step by step
            mujoco.mj_step(heavy, d_heavy)
            mujoco.mj_step(light, d_light)
        np.testing.assert_array_equal(d_heavy.qpos, solo["heavy"])
        np.testing.assert_array_equal(d_light.qpos, solo["light"])
        # a model without the plugin in the same process sees no fluid
        other = mjcf.load("line")
        np.testing.assert_array_equal(
            run(other, 300, kicked(other)).qpos, _bare(mjcf.load("line"), 300)
        )
    finally:
        p1.uninstall()
        p2.uninstall()
    assert mujoco.get_mjcb_passive() is None


def _bare(model: mujoco.MjModel, steps: int) -> np.ndarray:
    return run(model, steps, kicked(model)).qpos.copy()


def test_a_previous_passive_callback_keeps_running_and_is_restored() -> None:
    calls = []

    def user_callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        calls.append(m.nq)

    mujoco.set_mjcb_passive(user_callback)
    try:
        model = mjcf.load("line")
        with hydro_plugin.installed(model):
            run(model, 5)
            assert len(calls) == 5  # still called, for our model too
        assert mujoco.get_mjcb_passive() is user_callback
    finally:
        mujoco.set_mjcb_passive(None)


@pytest.mark.parametrize(
    "implementation", ["python", pytest.param("compiled", marks=pytest.mark.compiled)]
)
def test_unsupported_integrators_are_refused(implementation: str) -> None:
    model = mjcf.load("line")
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    with pytest.raises(ValueError, match="IMPLICITFAST"):
        hydro_plugin.install(model, implementation)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with hydro_plugin.installed(model, implementation):
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICIT
        error = RuntimeError if implementation == "python" else mujoco.FatalError
        with pytest.raises(error, match="IMPLICIT"):
            mujoco.mj_step(model, mujoco.MjData(model))


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_each_evaluation_is_the_exact_coupled_acceleration(integrator: str) -> None:
    """What MuJoCo computes as qacc solves (M + A_q) q'' = f + G_q, whatever the integrator."""
    from hydro_plugin.forces import generalized_terms
    from hydro_plugin.state import generalized_inertia

    config = builder.line_compliant(integrator=integrator, damping=0.7)
    model = builder.build_model(config)
    data = mujoco.MjData(model)
    initial_state(model, data, {"xi1": fig2_inputs()["xi1"]})
    data.qvel[:] += [0.3, -0.2, 0.1, 0.5]
    data.ctrl[:] = 0.2
    with hydro_plugin.installed(model) as plugin:
        mujoco.mj_forward(model, data)
        fluid = plugin.fluid
        _, G_q = generalized_terms(fluid, data.xpos[fluid.body_ids], data.qvel)
        inertia = generalized_inertia(model, data, fluid)
        damp = model.opt.timestep * np.diag(model.dof_damping) if integrator == "euler" else 0.0
        # MuJoCo's smooth force without the fluid, and the acceleration of the coupled system
        f = data.qfrc_smooth - (data.qfrc_passive - _passive_without_fluid(model, data))
        expected = np.linalg.solve(inertia + damp, f + G_q)
        mass = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass)
        applied = np.linalg.solve(mass + damp, data.qfrc_smooth)
        np.testing.assert_allclose(applied, expected, rtol=1e-10, atol=1e-12)


def _passive_without_fluid(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    scratch = mujoco.MjData(model)
    scratch.qpos[:], scratch.qvel[:], scratch.ctrl[:] = data.qpos, data.qvel, data.ctrl
    hydro_plugin.uninstall(model)
    try:
        mujoco.mj_forward(model, scratch)
    finally:
        hydro_plugin.install(model)
    return scratch.qfrc_passive.copy()


def test_installed_plugin_follows_model_lifetime() -> None:
    model = mjcf.load("line")
    hydro_plugin.install(model)
    assert mujoco.get_mjcb_passive() is not None
    del model
    import gc

    gc.collect()
    assert mujoco.get_mjcb_passive() is None


def test_plugin_runs_under_dm_control_physics() -> None:
    from dm_control import mujoco as dm_mujoco

    physics = dm_mujoco.Physics.from_xml_path(str(mjcf.path("line")))
    with hydro_plugin.installed(physics.model.ptr) as plugin:
        physics.step()
        assert plugin.ncalls > 0
    assert math.isfinite(physics.data.qpos[0])


def test_models_compile_while_a_plugin_is_installed() -> None:
    """mujoco 4.0.1 cannot compile while a Python callback is set; our loaders guard against it."""
    model = mjcf.load("line")
    with hydro_plugin.installed(model):
        other = mjcf.load("planar")
        built = builder.build_model(builder.line(rho=2.0))
        with hydro_plugin.suspended():
            direct = mujoco.MjModel.from_xml_path(str(mjcf.path("perpendicular")))
        assert mujoco.get_mjcb_passive() is not None
    assert other.nq == 6 and built.nq == 4 and direct.nq == 6


def test_spheres_collide_through_contact_and_forces_stay_finite() -> None:
    """Driven together, the spheres meet in MuJoCo contact, do not pass, and bounce apart."""
    from hydro_plugin.state import linear_momentum

    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qvel[model.joint("x1").dofadr[0]] = 1.0
    data.qvel[model.joint("x2").dofadr[0]] = -1.0
    contact = 4.0  # R1 + R2
    separations = []
    with hydro_plugin.installed(model):
        p0 = linear_momentum(model, data)
        for _ in range(8000):  # 4 s: they meet at t ~ 2
            mujoco.mj_step(model, data)
            separations.append(data.qpos[model.joint("x2").qposadr[0]] - data.qpos[0])
        assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qfrc_passive))
        np.testing.assert_allclose(linear_momentum(model, data), p0, atol=1e-6)
    separations = np.array(separations)
    assert separations.min() > 0.97 * contact  # soft contact overlaps a little, never passes
    assert separations.min() < 1.001 * contact  # they did touch
    assert separations[-1] > separations.min() + 0.1  # and came apart again


def test_a_third_sphere_added_in_mjcf_joins_the_fluid() -> None:
    """No code change: a body listed in hydro/spheres is a fluid sphere; momentum is conserved."""
    from hydro_plugin.state import linear_momentum

    spec = builder.build_spec(builder.planar())
    body = spec.worldbody.add_body(name="sphere3", pos=[0.0, 6.0, 0.0])
    body.add_joint(name="x3", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    body.add_joint(name="y3", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0])
    body.mass = 2.0 / 3.0 * math.pi * 1.0**3  # hollow: the isolated added mass only
    body.ipos = [0, 0, 0]
    body.inertia = [0.4 * body.mass] * 3
    body.explicitinertial = True
    spec.text("hydro/spheres").data = "sphere1 sphere2 sphere3"
    with hydro_plugin.suspended():
        model = spec.compile()
    data = mujoco.MjData(model)
    data.qvel[model.joint("y3").dofadr[0]] = -0.5
    with hydro_plugin.installed(model) as plugin:
        assert len(plugin.fluid.spheres) == 3
        p0 = linear_momentum(model, data)
        for _ in range(2000):
            mujoco.mj_step(model, data)
        # Euler is first order in momentum too: 5e-6 drift on |p| = 1.1 measured here
        np.testing.assert_allclose(linear_momentum(model, data), p0, atol=2e-5)
    # the third sphere moved the others through the fluid
    bare = mujoco.MjData(model)
    bare.qvel[model.joint("y3").dofadr[0]] = -0.5
    for _ in range(2000):
        mujoco.mj_step(model, bare)
    assert np.abs(bare.qpos - data.qpos).max() > 1e-4
