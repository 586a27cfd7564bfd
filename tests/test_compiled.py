"""The compiled (numba) fluid callback against the Python one: same forces, same trajectories,
installation that restores what was there, compilation while installed, and the GIL released."""

from __future__ import annotations

import ctypes
import gc
import math
import sys
import threading
import time

import mujoco
import numpy as np
import pytest

pytest.importorskip("numba")

import hydro_plugin  # noqa: E402
import mjcf  # noqa: E402
from hydro_plugin import compiled  # noqa: E402
from mjcf import builder  # noqa: E402

#: agreement between the implementations, relative to the force (or acceleration) scale
RTOL = 1e-12
GENERIC = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


def three_spheres(integrator: str = "euler") -> mujoco.MjModel:
    """A planar two-sphere model plus a third sphere on x, y slides (as test_fluid_forces)."""
    rho = 1.3
    config = builder.planar(
        rho=rho, R=(2.0, 1.5), positions=((-4.0, 0.0), (4.0, 1.0)), integrator=integrator
    )
    spec = builder.build_spec(config)
    builder.add_fluid_sphere(spec, "sphere3", R=1.0, position=(0.0, 7.0), m=5.0)
    with hydro_plugin.suspended():
        return spec.compile()


def models() -> dict[str, mujoco.MjModel]:
    out = {name: mjcf.load(name) for name in mjcf.MODEL_NAMES}
    out["three_spheres"] = three_spheres()
    out["line_compliant_damped_rk4"] = builder.build_model(
        builder.line_compliant(damping=0.7, integrator="rk4")
    )
    out["perpendicular_damped_lamb"] = builder.build_model(
        builder.perpendicular(damping=0.4, variant="lamb")
    )
    return out


MODELS = models()


def random_state(model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
    """A random, separated state with velocities, controls and applied forces."""
    fluid = hydro_plugin.read_fluid_model(model)
    mujoco.mj_resetData(model, data)
    qpos0 = data.qpos.copy()
    radii = fluid.radii
    while True:
        data.qpos[:] = qpos0 + rng.uniform(-0.6, 0.6, model.nq)
        mujoco.mj_kinematics(model, data)
        centres = data.xpos[fluid.body_ids]
        gaps = [
            np.linalg.norm(centres[j] - centres[i]) / (radii[i] + radii[j]) for i, j in fluid.pairs
        ]
        if min(gaps) > 1.05:
            break
    data.qvel[:] = rng.normal(size=model.nv)
    data.ctrl[:] = rng.normal(scale=0.3, size=model.nu)
    data.qfrc_applied[:] = rng.normal(size=model.nv)
    data.xfrc_applied[fluid.body_ids[0]] = rng.normal(size=6)
    data.time = rng.uniform(0, 10)


def forward(model: mujoco.MjModel, data: mujoco.MjData, implementation: str) -> tuple:
    with hydro_plugin.installed(model, implementation):
        mujoco.mj_forward(model, data)
    return data.qfrc_passive.copy(), data.qacc.copy()


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("name", list(MODELS))
def test_generalized_forces_agree_with_the_python_callback(name: str, integrator: str) -> None:
    model = MODELS[name]
    saved = model.opt.integrator
    model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    try:
        data = mujoco.MjData(model)
        rng = np.random.default_rng(abs(hash(name)) % 2**32)
        for _ in range(10):
            random_state(model, data, rng)
            state = data.qpos.copy(), data.qvel.copy()
            mujoco.mj_forward(model, data)
            bare = data.qfrc_passive.copy()
            passive_py, qacc_py = forward(model, data, "python")
            passive_c, qacc_c = forward(model, data, "compiled")
            np.testing.assert_array_equal(data.qpos, state[0])
            np.testing.assert_array_equal(data.qvel, state[1])
            fluid = passive_py - bare
            assert np.abs(fluid).max() > 1e-6  # the fluid force is there
            scale = max(np.abs(passive_py).max(), np.abs(fluid).max())
            assert np.abs(passive_c - passive_py).max() <= RTOL * scale
            assert relative(qacc_c, qacc_py) <= RTOL
    finally:
        model.opt.integrator = saved


def test_a_python_control_callback_is_called_by_the_compiled_callback() -> None:
    model = mjcf.load("line")
    calls = []

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        calls.append(1)
        d.ctrl[:] = 0.3 * np.sin(d.time + np.arange(m.nu)) - 0.2 * d.qpos[: m.nu]

    data = mujoco.MjData(model)
    random_state(model, data, np.random.default_rng(4))
    mujoco.set_mjcb_control(control)
    try:
        passive_py, qacc_py = forward(model, data, "python")
        n_python = len(calls)
        passive_c, qacc_c = forward(model, data, "compiled")
        assert len(calls) - n_python == n_python == 2  # once by the plugin, once by MuJoCo
    finally:
        mujoco.set_mjcb_control(None)
    assert relative(passive_c, passive_py) <= RTOL
    assert relative(qacc_c, qacc_py) <= RTOL


def trajectory(model: mujoco.MjModel, implementation: str, steps: int) -> np.ndarray:
    data = mujoco.MjData(model)
    data.qvel[:] = np.linspace(-0.4, 0.5, model.nv)
    out = np.zeros((steps, model.nq + model.nv))
    with hydro_plugin.installed(model, implementation):
        for k in range(steps):
            data.ctrl[:] = 0.4 * math.sin(3.0 * data.time)
            mujoco.mj_step(model, data)
            out[k, : model.nq], out[k, model.nq :] = data.qpos, data.qvel
    return out


@pytest.mark.parametrize("name", ["line", "line_compliant_damped_rk4", "planar", "three_spheres"])
def test_rollouts_are_the_same(name: str) -> None:
    model = MODELS[name]
    python, compiled_run = trajectory(model, "python", 400), trajectory(model, "compiled", 400)
    assert relative(compiled_run, python) <= 1e-12
    assert np.abs(python - trajectory(model, "python", 1)[0]).max() > 1e-3  # it moved


def test_install_and_uninstall_restore_no_callback() -> None:
    model = mjcf.load("line")
    plugin = hydro_plugin.install(model, implementation="compiled")
    assert isinstance(plugin, compiled.CompiledFluidPlugin) and plugin.active
    assert hydro_plugin.plugin_for(model) is plugin
    assert mujoco.get_mjcb_passive() is compiled.passive_callback.ctypes
    mujoco.mj_step(model, mujoco.MjData(model))
    assert plugin.ncalls == 1
    hydro_plugin.uninstall(model)
    assert not plugin.active and hydro_plugin.plugin_for(model) is None
    assert mujoco.get_mjcb_passive() is None
    plugin.uninstall()  # idempotent


def test_a_previous_c_callback_keeps_running_and_is_restored() -> None:
    calls = []
    previous = GENERIC(lambda m, d: calls.append(m))
    mujoco.set_mjcb_passive(previous)
    try:
        model = mjcf.load("line")
        with hydro_plugin.installed(model, "compiled"):
            data = mujoco.MjData(model)
            for _ in range(5):
                mujoco.mj_step(model, data)
            assert len(calls) == 5  # still called, for our model too
        assert mujoco.get_mjcb_passive() is previous
    finally:
        mujoco.set_mjcb_passive(None)


def test_a_previous_python_callback_is_refused_and_auto_falls_back() -> None:
    def user_callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        pass

    model = mjcf.load("line")
    mujoco.set_mjcb_passive(user_callback)
    try:
        with pytest.raises(ValueError, match="Python passive callback"):
            hydro_plugin.install(model, implementation="compiled")
        assert mujoco.get_mjcb_passive() is user_callback
        with hydro_plugin.installed(model, "auto") as plugin:
            assert plugin.implementation == "python"
        assert mujoco.get_mjcb_passive() is user_callback
    finally:
        mujoco.set_mjcb_passive(None)
    with hydro_plugin.installed(model, "auto") as plugin:
        assert plugin.implementation == "compiled"


def test_one_implementation_per_process() -> None:
    first, second = mjcf.load("line"), mjcf.load("planar")
    with hydro_plugin.installed(first, "compiled"):
        with pytest.raises(RuntimeError, match="compiled fluid callback serves other models"):
            hydro_plugin.install(second, implementation="python")
        with hydro_plugin.installed(second, "auto") as plugin:
            assert plugin.implementation == "compiled"
    with hydro_plugin.installed(first, "python"):
        with pytest.raises(RuntimeError, match="Python fluid callback serves other models"):
            hydro_plugin.install(second, implementation="compiled")
        with hydro_plugin.installed(second, "auto") as plugin:
            assert plugin.implementation == "python"
        # the same model may switch: installing again replaces the first
        switched = hydro_plugin.install(first, implementation="compiled")
        assert switched.active and hydro_plugin.plugin_for(first) is switched
        assert mujoco.get_mjcb_passive() is compiled.passive_callback.ctypes
        switched.uninstall()
    assert mujoco.get_mjcb_passive() is None
    with pytest.raises(ValueError, match="implementation"):
        hydro_plugin.install(first, implementation="fortran")


def test_models_compile_while_the_compiled_callback_is_installed() -> None:
    model = mjcf.load("line")
    with hydro_plugin.installed(model, "compiled") as plugin:
        direct = mujoco.MjModel.from_xml_path(str(mjcf.path("perpendicular")))  # no suspended()
        spec = builder.build_spec(builder.line(rho=2.0)).compile()
        assert direct.nq == 6 and spec.nq == 4
        assert mujoco.get_mjcb_passive() is compiled.passive_callback.ctypes
        mujoco.mj_step(model, mujoco.MjData(model))
        assert plugin.ncalls == 1  # compiling other models did not run our forces


def test_models_with_different_parameters_share_the_compiled_callback() -> None:
    heavy = builder.build_model(builder.line(rho=3.0))
    light = builder.build_model(builder.line(rho=1.0, R=(1.5, 1.8), variant="lamb"))
    solo = {}
    for name, model in (("heavy", heavy), ("light", light)):
        solo[name] = {impl: trajectory(model, impl, 300) for impl in ("python", "compiled")}
        assert relative(solo[name]["compiled"], solo[name]["python"]) <= 1e-12
    assert np.abs(solo["heavy"]["compiled"] - solo["light"]["compiled"]).max() > 1e-3
    with hydro_plugin.installed(heavy, "compiled"), hydro_plugin.installed(light, "compiled"):
        d_heavy, d_light = mujoco.MjData(heavy), mujoco.MjData(light)
        for data, model in ((d_heavy, heavy), (d_light, light)):
            data.qvel[:] = np.linspace(-0.4, 0.5, model.nv)
        for k in range(300):  # alternate the two models step by step
            for data, model, name in ((d_heavy, heavy, "heavy"), (d_light, light, "light")):
                data.ctrl[:] = 0.4 * math.sin(3.0 * data.time)
                mujoco.mj_step(model, data)
                np.testing.assert_array_equal(data.qpos, solo[name]["compiled"][k, : model.nq])
        other = mjcf.load("line")  # a model without the plugin sees no fluid
        d_other = mujoco.MjData(other)
        d_other.qvel[:] = np.linspace(-0.4, 0.5, other.nv)
        mujoco.mj_step(other, d_other)
    reference = mujoco.MjData(other)
    reference.qvel[:] = np.linspace(-0.4, 0.5, other.nv)
    mujoco.mj_step(other, reference)
    np.testing.assert_array_equal(d_other.qpos, reference.qpos)
    assert mujoco.get_mjcb_passive() is None


def test_unsupported_integrators_still_raise() -> None:
    model = mjcf.load("line")
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    with pytest.raises(ValueError, match="IMPLICITFAST"):
        hydro_plugin.install(model, implementation="compiled")
    assert mujoco.get_mjcb_passive() is None
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with hydro_plugin.installed(model, "compiled"):
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICIT
        with pytest.raises(mujoco.FatalError, match="IMPLICIT"):
            mujoco.mj_step(model, mujoco.MjData(model))
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        mujoco.mj_step(model, mujoco.MjData(model))  # and it recovers


def test_broken_states_raise_naming_the_joint_or_actuator() -> None:
    model = mjcf.load("line")
    with hydro_plugin.installed(model, "compiled"):
        data = mujoco.MjData(model)
        data.qvel[model.joint("xi2").dofadr[0]] = np.nan
        with pytest.raises(mujoco.FatalError, match="non-finite qvel of joint 'xi2'"):
            mujoco.mj_forward(model, data)
        data = mujoco.MjData(model)
        data.ctrl[1] = np.inf
        with pytest.raises(mujoco.FatalError, match="non-finite ctrl of actuator"):
            mujoco.mj_forward(model, data)
        data = mujoco.MjData(model)
        data.qpos[model.joint("x1").qposadr[0]] = 4.0  # sphere1 on sphere2's centre (x = 4)
        data.qpos[model.joint("x2").qposadr[0]] = 4.0
        with pytest.raises(mujoco.FatalError, match="coincident centres"):
            mujoco.mj_forward(model, data)
        mujoco.mj_forward(model, mujoco.MjData(model))  # fine again


def test_installed_plugin_follows_model_lifetime() -> None:
    model = mjcf.load("line")
    hydro_plugin.install(model, implementation="compiled")
    assert compiled.installed_models() == 1
    del model
    gc.collect()
    assert compiled.installed_models() == 0
    assert mujoco.get_mjcb_passive() is None


def test_plugin_runs_under_dm_control_physics() -> None:
    from dm_control import mujoco as dm_mujoco

    physics = dm_mujoco.Physics.from_xml_path(str(mjcf.path("line")))
    with hydro_plugin.installed(physics.model.ptr, "compiled") as plugin:
        physics.step()
        assert plugin.ncalls > 0
    assert math.isfinite(physics.data.qpos[0])


def _rollout_inputs(model: mujoco.MjModel, nbatch: int, nstep: int):
    data = mujoco.MjData(model)
    data.qvel[:] = np.linspace(-0.4, 0.5, model.nv)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    control = 0.1 * np.sin(np.arange(nstep) * model.opt.timestep * 3.0)[None, :, None]
    return np.tile(state, (nbatch, 1)), np.tile(control, (nbatch, 1, model.nu))


def test_threaded_rollout_matches_stepping_and_never_takes_the_gil() -> None:
    rollout = pytest.importorskip("mujoco.rollout")
    model = builder.build_model(builder.line_compliant(damping=0.7))
    nbatch, nstep = 4, 4000
    initial, control = _rollout_inputs(model, nbatch, nstep)
    with hydro_plugin.installed(model, "compiled"):
        datas = [mujoco.MjData(model) for _ in range(2)]
        states, _ = rollout.rollout(model, datas, initial, control)
        # the same trajectory with mj_step
        data = mujoco.MjData(model)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        mujoco.mj_setState(model, data, initial[0], spec)
        for k in range(200):
            data.ctrl[:] = control[0, k]
            mujoco.mj_step(model, data)
        state = np.zeros(initial.shape[1])
        mujoco.mj_getState(model, data, state, spec)
        np.testing.assert_array_equal(states[0, 199], state)
        np.testing.assert_array_equal(states[3], states[0])

        # Run a longer rollout in a thread while this thread keeps the GIL (busy in Python with
        # a 60 s switch interval): it can only finish if the callback never takes the GIL.
        initial, control = _rollout_inputs(model, nbatch, 12 * nstep)
        out = np.full((nbatch, control.shape[1], initial.shape[1]), np.nan)
        worker = threading.Thread(
            target=rollout.rollout, args=(model, datas, initial, control), kwargs={"state": out}
        )
        worker.start()
        while np.isnan(out[0, 0, 0]) and worker.is_alive():  # wait (releasing the GIL) until
            time.sleep(1e-4)  # the rollout runs
        interval = sys.getswitchinterval()
        sys.setswitchinterval(60.0)
        try:
            already = not np.isnan(out[:, -1]).any()
            start, finished = time.perf_counter(), False
            while time.perf_counter() - start < 20.0:  # a busy loop in Python holds the GIL
                if not np.isnan(out[:, -1]).any():
                    finished = True
                    break
        finally:
            sys.setswitchinterval(interval)
        worker.join()
        assert not already, "the rollout was over before the check began: make it longer"
        assert finished, "the rollout did not finish while another thread held the GIL"
        np.testing.assert_array_equal(out[:, :nstep], states)
