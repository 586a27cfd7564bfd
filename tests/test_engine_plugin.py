"""The fluid as a MuJoCo engine plugin: a model that declares it carries the fluid into every way
MuJoCo steps it, with nothing installed and no process-wide callback.

Every stepping path is compared with plain ``mj_step`` on the same model, controls changed every
step, and must give the bit-identical trajectory.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
import threading
from pathlib import Path

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np
import pytest
from helpers import bare_model, controls, kick, row, state, trajectory

import mjcf
from hydro_plugin.engine import layout
from mjcf import builder

ROOT = Path(__file__).resolve().parent.parent
NSTEP = 300


def models() -> dict[str, mujoco.MjModel]:
    return {
        "line": mjcf.load("line"),  # Euler, two servos
        "planar": mjcf.load("planar"),  # Euler, spheres free in the plane
        # RK4, with a damped spring: Euler's implicit damping is not involved, RK4's stages are
        "line_compliant_rk4": builder.build_model(
            builder.line_compliant(damping=0.7, integrator="rk4")
        ),
    }


MODELS = models()


def reference_states(model: mujoco.MjModel, nstep: int) -> np.ndarray:
    data = kick(model, mujoco.MjData(model))
    u = controls(model, nstep)
    out = []
    for k in range(nstep):
        data.ctrl[:] = u[k]
        mujoco.mj_step(model, data)
        out.append(state(model, data))
    return np.array(out)


# ------------------------------------------------------------------ the fluid is there
def test_the_fluid_changes_the_motion_and_is_reported_in_qfrc_fluid() -> None:
    model, bare = mjcf.load("line"), bare_model(mjcf.path("line"))
    assert model.nplugin == 1 and bare.nplugin == 0
    with_fluid, without = trajectory(model, 1000), trajectory(bare, 1000)
    assert np.abs(with_fluid - without).max() > 1e-2
    data = kick(model, mujoco.MjData(model))
    mujoco.mj_forward(model, data)
    assert np.abs(data.qfrc_fluid).max() > 1e-3
    # qfrc_passive is MuJoCo's springs and dampers plus the fluid, and nothing else
    np.testing.assert_allclose(
        data.qfrc_passive,
        data.qfrc_spring + data.qfrc_damper + data.qfrc_gravcomp + data.qfrc_fluid,
        rtol=1e-14,
        atol=1e-12,
    )
    bare_data = kick(bare, mujoco.MjData(bare))
    mujoco.mj_forward(bare, bare_data)
    np.testing.assert_array_equal(bare_data.qfrc_fluid, 0.0)
    assert mujoco.get_mjcb_passive() is None  # nothing process-wide was set


def test_several_datas_of_one_model_are_independent() -> None:
    model = MODELS["planar"]
    solo = trajectory(model, 200)
    a, b = kick(model, mujoco.MjData(model)), kick(model, mujoco.MjData(model))
    u = controls(model, 200)
    b.ctrl[:] = 0.5
    mujoco.mj_step(model, b)  # b is one step ahead, with other controls
    for k in range(200):
        a.ctrl[:] = u[k]
        mujoco.mj_step(model, a)
        b.ctrl[:] = -u[k]
        mujoco.mj_step(model, b)
    np.testing.assert_array_equal(row(a), solo[-1])


def test_reset_data_starts_the_same_run_again() -> None:
    model = MODELS["line_compliant_rk4"]
    data = kick(model, mujoco.MjData(model))
    first = trajectory(model, 150, data)
    mujoco.mj_resetData(model, data)
    np.testing.assert_array_equal(trajectory(model, 150, kick(model, data)), first)


# ------------------------------------------------------------------ stepping paths
@pytest.mark.parametrize("name", list(MODELS))
def test_mj_step1_set_ctrl_mj_step2_is_mj_step(name: str) -> None:
    model = MODELS[name]
    data = kick(model, mujoco.MjData(model))
    u = controls(model, NSTEP)
    out = []
    for k in range(NSTEP):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = u[k]  # after the passive stage: the plugin redoes the step
        mujoco.mj_step2(model, data)
        out.append(row(data))
    np.testing.assert_array_equal(np.array(out), trajectory(model, NSTEP))


def step(model: mujoco.MjModel, data: mujoco.MjData, inputs, staged: bool = True) -> None:
    """One step with `inputs(data)` (the new ctrl, a write) set after the passive stage: the
    stages one by one, then the integrator mj_step would call; or, not staged, set before
    mj_step."""
    if not staged:
        inputs(data)
        mujoco.mj_step(model, data)
        return
    mujoco.mj_fwdPosition(model, data)
    mujoco.mj_fwdVelocity(model, data)
    inputs(data)
    mujoco.mj_fwdActuation(model, data)
    mujoco.mj_fwdAcceleration(model, data)
    mujoco.mj_fwdConstraint(model, data)
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        mujoco.mj_RungeKutta(model, data, 4)
    else:
        mujoco.mj_Euler(model, data)


@pytest.mark.parametrize("name", list(MODELS))
def test_stages_one_by_one_with_a_new_ctrl_then_the_integrator_are_mj_step(name: str) -> None:
    """mj_fwdPosition and mj_fwdVelocity (the fluid solved for the old controls), a new ctrl,
    the acceleration stages, then the integrator mj_step would call: the plugin redoes the
    step, so each is mj_step's. (Under RK4 mj_RungeKutta's later stages saw the new controls
    and the step went uncorrected: 1e-3 off in qvel, found by a helper trying the product.)"""
    model = MODELS[name]
    data = kick(model, mujoco.MjData(model))
    u = controls(model, NSTEP)
    out = []
    for k in range(NSTEP):
        step(model, data, lambda d, u=u[k]: np.copyto(d.ctrl, u))
        out.append(row(data))
    np.testing.assert_array_equal(np.array(out), trajectory(model, NSTEP))


def test_a_state_written_between_the_stages_is_not_undone_under_rk4() -> None:
    """A qvel written after mj_fwdVelocity, before mj_RungeKutta, is not undone by a redo from
    the evaluation's snapshot (the first version of the RK4 redo did that, exactly: a reviewer
    found it). Such a step is not redone at all: it integrates the written state with the first
    stage's fluid force of the old controls (README, 'calling the stages one by one')."""
    model = MODELS["line_compliant_rk4"]

    def stepped(write: bool, staged: bool) -> np.ndarray:
        data = kick(model, mujoco.MjData(model))
        data.ctrl[:] = 0.3
        mujoco.mj_step(model, data)

        def inputs(d: mujoco.MjData) -> None:
            d.ctrl[:] = 0.7
            d.qvel[0] += 0.05 if write else 0.0

        step(model, data, inputs, staged)
        return np.r_[data.qpos, data.qvel]

    got = stepped(write=True, staged=True)
    assert np.abs(got - stepped(write=False, staged=False)).max() > 1e-3
    assert np.abs(got - stepped(write=False, staged=True)).max() > 1e-3


def _free_spheres_with_filters() -> mujoco.MjModel:
    """Two free spheres under RK4, each with an internal mass driven through a first-order
    filter (activations): quaternions and act in the state."""
    from mjcf.fluid import declare_fluid, tag_fluid_sphere

    spec = mujoco.MjSpec()
    spec.option.gravity = [0, 0, 0]
    spec.option.timestep = 2e-3
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    declare_fluid(spec, 1.0, "paper")
    for name, pos in (("a", (0, 0, 0)), ("b", (2.6, 0.4, 0.2))):
        body = spec.worldbody.add_body(name=name, pos=list(pos), mass=1.0, ipos=[0, 0, 0],
                                       inertia=[0.6] * 3, explicitinertial=True)  # fmt: skip
        body.add_freejoint(name=f"{name}_free")
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1, 0, 0], contype=0, conaffinity=0)
        tag_fluid_sphere(body)
        builder.add_ballast(body, 1.0, 1.0)
        mass = body.add_body(name=f"{name}_m", mass=2.0, ipos=[0, 0, 0], inertia=[0.1] * 3,
                             explicitinertial=True)  # fmt: skip
        mass.add_joint(name=f"{name}_xi", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0.3, 0])
        servo = spec.add_actuator(name=f"{name}_servo", target=f"{name}_xi",
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)  # fmt: skip
        servo.gainprm[0], servo.biastype, servo.biasprm[1] = 50, mujoco.mjtBias.mjBIAS_AFFINE, -50
        servo.dyntype, servo.dynprm[0] = mujoco.mjtDyn.mjDYN_FILTER, 0.05
    return spec.compile()


def test_staged_rk4_with_quaternions_not_of_unit_length_and_activations_is_mj_step() -> None:
    """mj_integratePos normalizes quaternions, so the second stage of a start written with a
    non-unit one is matched forwards, as MuJoCo forms it (a reviewer found the first check,
    run backwards, missed it: 3e-4 off); activations are part of the state matched."""
    model = _free_spheres_with_filters()

    def run(staged: bool) -> np.ndarray:
        data = mujoco.MjData(model)
        data.qvel[:] = np.linspace(0.4, -0.5, model.nv)
        data.qpos[3:7] = [1.0, 0.2, -0.1, 0.3]
        out = []
        for k in range(20):
            u = 0.8 * np.sin(0.3 * k + np.arange(model.nu))
            step(model, data, lambda d, u=u: np.copyto(d.ctrl, u), staged)
            out.append(np.r_[data.qpos, data.qvel, data.act])
        return np.array(out)

    assert model.na == 2
    np.testing.assert_array_equal(run(staged=True), run(staged=False))


def test_an_act_written_between_the_stages_is_not_undone_under_rk4() -> None:
    """An act written with the new ctrl after mj_fwdVelocity is not replaced by the snapshot's
    in a redo (a reviewer found it was): the step is not redone (README)."""
    model = _free_spheres_with_filters()

    def stepped(write: bool) -> np.ndarray:
        data = mujoco.MjData(model)
        data.qvel[:] = np.linspace(0.4, -0.5, model.nv)
        data.ctrl[:] = 0.3
        mujoco.mj_step(model, data)

        def inputs(d: mujoco.MjData) -> None:
            d.ctrl[:] = 0.7
            if write:
                d.act[:] = 0.9

        step(model, data, inputs)
        return np.r_[data.qpos, data.qvel, data.act]

    assert np.abs(stepped(write=True) - stepped(write=False)).max() > 1e-3


def test_one_mjdata_switched_between_simulations_half_a_step_apart_steps_each() -> None:
    """mj_step1 of one simulation, mj_setState to another half a step later with other
    controls, then mj_step1 and mj_step2: the second one's step is its own mj_step exactly
    (its evaluation looks like a second RK4 stage of the first's, with inputs changed; the
    first version of the RK4 redo took it for one and redid the step from the first's state)."""
    model = MODELS["line_compliant_rk4"]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_CTRL
    other = mujoco.MjData(model)
    other.qvel[:] = -0.3
    other.time, other.ctrl[:] = 0.5 * model.opt.timestep, 0.6
    saved = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, other, saved, spec)
    data = kick(model, mujoco.MjData(model))
    data.ctrl[:] = 0.2
    mujoco.mj_step1(model, data)
    mujoco.mj_setState(model, data, saved, spec)
    mujoco.mj_step1(model, data)
    mujoco.mj_step2(model, data)
    mujoco.mj_step(model, other)
    np.testing.assert_array_equal(row(data), row(other))


@pytest.mark.parametrize("name", list(MODELS))
def test_threaded_rollout_is_mj_step(name: str) -> None:
    model = MODELS[name]
    reference = reference_states(model, NSTEP)
    initial = state(model, kick(model, mujoco.MjData(model)))
    nbatch = 4
    u = np.tile(controls(model, NSTEP), (nbatch, 1, 1))
    datas = [mujoco.MjData(model) for _ in range(2)]  # two threads
    states, _ = mujoco.rollout.rollout(model, datas, np.tile(initial, (nbatch, 1)), u)
    for k in range(nbatch):
        np.testing.assert_array_equal(states[k], reference)


def base_xml() -> str:
    return builder.to_xml(builder.planar())


def _planar(density: float = 1.0, variant: str = "paper", k: float = 0.0) -> mujoco.MjModel:
    config = builder.planar(variant=variant, rho=density)
    model = builder.build_model(config)
    model.jnt_stiffness[:] = k  # (not part of the fluid's declaration)
    return model


def test_models_that_share_one_mjdata_must_declare_the_same_fluid() -> None:
    """mujoco.rollout and mujoco.batch.Batch step many models with one mjData, whose fluid the
    plugin set up from the model it was made from. Models that differ elsewhere (here a joint
    stiffness) step exactly as alone; a model with another density or variant, or a third
    sphere, is refused, where it used to be stepped silently with the first model's fluid
    (0.55 off in 2 s at density 3 against 1; the third sphere left out of the fluid)."""
    base, stiff = _planar(), _planar(k=3.0)
    initial = state(base, kick(base, mujoco.MjData(base)))
    u = np.tile(controls(base, 50), (2, 1, 1))
    states, _ = mujoco.rollout.rollout([base, stiff], mujoco.MjData(base),
                                       np.tile(initial, (2, 1)), u)  # fmt: skip
    for k, model in enumerate((base, stiff)):
        np.testing.assert_array_equal(states[k], reference_states_from(model, initial, u[k]))
    message = "declares another fluid .* than the model its mjData was made from"
    fixed = ('<body name="fixed" pos="0 9 0"><geom size="2" contype="0" conaffinity="0"/>'
             '<plugin instance="fluid"/></body></worldbody>')  # fmt: skip
    third = mujoco.MjModel.from_xml_string(  # a third sphere, fixed: the same state size
        base_xml().replace("</worldbody>", fixed, 1)
    )
    for other in (_planar(density=3.0), _planar(variant="lamb"), third):
        with pytest.raises(mujoco.FatalError, match=message):
            mujoco.rollout.rollout([base, other], mujoco.MjData(base),
                                   np.tile(initial, (2, 1)), u)  # fmt: skip
        batch = mujoco.batch.Batch(base, 2, nthread=1)
        if other is third:  # (Batch refuses a model of another mjData layout itself)
            with pytest.raises(mujoco.FatalError, match="layout"):
                batch.set_models([base, other])
        else:
            batch.set_models([base, other])
            with pytest.raises(mujoco.batch.SimulationError, match=message):
                batch.reset()
        # (its mjData are the threads', and any trajectory may run on any: one call per fluid)
        states, _ = mujoco.rollout.rollout(other, mujoco.MjData(other), initial, u[1])
        np.testing.assert_array_equal(states[0], reference_states_from(other, initial, u[1]))


def reference_states_from(model: mujoco.MjModel, initial: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The states of plain mj_steps of `model` from the full state `initial` under controls u."""
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_setState(model, data, initial, spec)
    out = np.empty((len(u), initial.size))
    for k, ctrl in enumerate(u):
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
        mujoco.mj_getState(model, data, out[k], spec)
    return out


_FAILING_ROLLOUT = """
import json, sys
sys.path.insert(0, sys.argv[2])
import mujoco, mujoco.rollout, numpy as np
from helpers import controls, kick, state
model = mujoco.MjModel.from_xml_path(sys.argv[1])
initial = state(model, kick(model, mujoco.MjData(model)))
u = np.tile(controls(model, 100), (3, 1, 1))
u[1, 40:, 0] = np.nan  # trajectory 1 gets a broken control from step 40 on
datas = [mujoco.MjData(model) for _ in range(2)]
states, _ = mujoco.rollout.rollout(model, datas, np.tile(initial, (3, 1)), u)
np.save(sys.argv[3], states)
"""


def test_a_fluid_error_in_a_threaded_rollout_ends_only_its_trajectory(tmp_path: Path) -> None:
    """Worker threads of mujoco.rollout do not turn MuJoCo errors into exceptions: the plugin's
    failure must not end the process, must not pass for physics, and must not touch the other
    trajectories. (Run apart, so that a regression cannot take the test session down.)"""
    out = tmp_path / "states.npy"
    proc = subprocess.run(
        [sys.executable, "-c", _FAILING_ROLLOUT, str(mjcf.path("line")), str(ROOT / "tests"), out],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "non-finite ctrl of actuator 'servo_xi1'" in proc.stdout + proc.stderr
    states, reference = np.load(out), reference_states(MODELS["line"], 100)
    np.testing.assert_array_equal(states[0], reference)
    np.testing.assert_array_equal(states[2], reference)
    np.testing.assert_array_equal(states[1, :40], reference[:40])
    assert np.isnan(states[1, 40:, 1:]).all()  # everything after the failure is visibly broken


@pytest.mark.parametrize("name", list(MODELS))
def test_batch_step_and_batch_rollout_are_mj_step(name: str) -> None:
    model = MODELS[name]
    reference = trajectory(model, NSTEP)
    batch = mujoco.batch.Batch(model, 3, nthread=2)
    batch.qvel[:] = kick(model, mujoco.MjData(model)).qvel
    u = controls(model, NSTEP)
    for k in range(NSTEP):
        batch.ctrl[:] = u[k]
        batch.step()
    for sim in range(3):
        np.testing.assert_array_equal(np.r_[batch.qpos[sim], batch.qvel[sim]], reference[-1, 1:])

    batch = mujoco.batch.Batch(model, 2, nthread=2)
    batch.qvel[:] = kick(model, mujoco.MjData(model)).qvel
    records = batch.rollout(
        NSTEP,
        control=np.tile(u, (2, 1, 1)),
        control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
        record=("qpos", "qvel"),
    )
    for sim in range(2):
        np.testing.assert_array_equal(records["qpos"][sim], reference[:, 1 : 1 + model.nq])
        np.testing.assert_array_equal(records["qvel"][sim], reference[:, 1 + model.nq :])


def test_batch_reports_a_fluid_error_for_its_simulation_only() -> None:
    model = MODELS["line"]
    reference = trajectory(model, 40)
    batch = mujoco.batch.Batch(model, 3, nthread=2)
    batch.qvel[:] = kick(model, mujoco.MjData(model)).qvel
    u = controls(model, 40)
    for k in range(40):
        batch.ctrl[:] = u[k]
        if k == 10:
            batch.ctrl[1, 0] = np.nan
            with pytest.raises(mujoco.batch.SimulationError, match="ctrl of actuator 'servo_xi1'"):
                batch.step()
            continue
        batch.step()
    for sim in (0, 2):
        np.testing.assert_array_equal(np.r_[batch.qpos[sim], batch.qvel[sim]], reference[-1, 1:])


@pytest.mark.parametrize("name", ["line", "line_compliant_rk4"])
def test_dm_control_legacy_stepping_is_mj_step(name: str) -> None:
    from dm_control import mujoco as dm_mujoco

    model = MODELS[name]
    physics = dm_mujoco.Physics.from_model(dm_mujoco.wrapper.MjModel(model))
    assert physics.legacy_step  # dm_control's default: mj_step2 ... mj_step1
    kick(physics.model.ptr, physics.data.ptr)
    physics.forward()
    u = controls(model, NSTEP)
    out = []
    for k in range(NSTEP):
        physics.set_control(u[k])  # after the passive stage of the previous mj_step1
        physics.step()
        out.append(row(physics.data.ptr))
    np.testing.assert_array_equal(np.array(out), trajectory(model, NSTEP))


def test_dm_control_from_xml_path_needs_no_install() -> None:
    from dm_control import mujoco as dm_mujoco

    physics = dm_mujoco.Physics.from_xml_path(str(mjcf.path("planar")))
    assert physics.model.ptr.nplugin == 1
    kick(physics.model.ptr, physics.data.ptr)
    physics.forward()
    u = controls(physics.model.ptr, NSTEP)
    for k in range(NSTEP):
        physics.set_control(u[k])
        physics.step()
    np.testing.assert_array_equal(row(physics.data.ptr), trajectory(MODELS["planar"], NSTEP)[-1])


def test_dm_control_legacy_step_keeps_a_velocity_written_before_it() -> None:
    """`physics.data.qvel[:] = v; physics.step()` (no forward) is common dm_control usage.

    Without the fluid, legacy stepping then integrates from v exactly as mj_step does; the
    fluid's redo of the step must not put the state back to the one of the last forward.
    """
    from dm_control import mujoco as dm_mujoco

    model = MODELS["line"]
    physics = dm_mujoco.Physics.from_model(dm_mujoco.wrapper.MjModel(model))
    kick(physics.model.ptr, physics.data.ptr)  # written after the constructor's forward
    u = controls(model, NSTEP)
    for k in range(NSTEP):
        physics.set_control(u[k])
        physics.step()
    reference = trajectory(model, NSTEP)[-1]
    # the first step uses passive forces of the stale velocity; anything near mj_step is fine,
    # losing the written velocity (0.4 on x1 over 0.15 s) is not
    np.testing.assert_allclose(row(physics.data.ptr), reference, atol=1e-3)


# ------------------------------------------------------------------ import mujoco alone
_FRESH = """
import json, sys
import mujoco
registered = "hydro_plugin" in sys.modules
callback_before = mujoco.get_mjcb_passive()
model = mujoco.MjModel.from_xml_path(sys.argv[1])
data = mujoco.MjData(model)
data.qvel[:] = [0.4 - 0.3 * k for k in range(model.nv)]
for k in range(200):
    data.ctrl[:] = 0.3
    mujoco.mj_step(model, data)
print(json.dumps({
    "entry_point_ran": registered, "nplugin": model.nplugin,
    "callback": repr(callback_before) + repr(mujoco.get_mjcb_passive()),
    "qpos": [float(x).hex() for x in data.qpos],
}))
"""


def test_import_mujoco_alone_registers_the_plugin(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _FRESH, str(mjcf.path("line"))],
        cwd=tmp_path,  # not the repository: the installed package's entry point does it
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["entry_point_ran"] and out["nplugin"] == 1
    assert out["callback"] == "NoneNone"
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qvel[:] = [0.4 - 0.3 * k for k in range(model.nv)]
    for _ in range(200):
        data.ctrl[:] = 0.3
        mujoco.mj_step(model, data)
    assert [float.fromhex(x) for x in out["qpos"]] == data.qpos.tolist()


# ------------------------------------------------------------------ threads
def test_two_models_in_two_threads_match_their_solo_runs() -> None:
    light, heavy = mjcf.load("line"), builder.build_model(builder.line(rho=2.0))
    nstep = 3000
    solo = {"light": trajectory(light, nstep), "heavy": trajectory(heavy, nstep)}
    assert np.abs(solo["light"] - solo["heavy"]).max() > 1e-3  # the densities matter
    results, errors = {}, []
    barrier = threading.Barrier(2)

    def run(name: str, model: mujoco.MjModel) -> None:
        try:
            barrier.wait()
            results[name] = trajectory(model, nstep)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [
        threading.Thread(target=run, args=item) for item in (("light", light), ("heavy", heavy))
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for name in solo:
        np.testing.assert_array_equal(results[name], solo[name])


# ------------------------------------------------------------------ struct layout
def test_layout_reads_a_live_model_and_data() -> None:
    model = MODELS["planar"]
    data = kick(model, mujoco.MjData(model))
    model.opt.timestep, data.time = 0.000321, 7.25
    try:
        layout.check(model, data)
        # the byte offsets the compiled plugin uses hold the bindings' own array addresses
        for struct, owner, names in (
            ("mjData", data, layout.DATA_ARRAYS),
            ("mjModel", model, layout.MODEL_ARRAYS),
        ):
            for name in names:
                array = getattr(owner, name)
                if array.size:  # an empty array's numpy address is not MuJoCo's pointer
                    at = ctypes.c_void_p.from_address(owner._address + layout.offset(struct, name))
                    assert at.value == array.ctypes.data, f"{struct}.{name}"
        step = ctypes.c_double.from_address(
            model._address + layout.offset("mjModel", "opt.timestep")
        )
        assert step.value == 0.000321
        time = ctypes.c_double.from_address(data._address + layout.offset("mjData", "time"))
        assert time.value == 7.25
    finally:
        model.opt.timestep = mjcf.load("planar").opt.timestep


def test_a_wrong_layout_is_refused_naming_the_mujoco_version(monkeypatch) -> None:
    model = MODELS["line"]
    data = mujoco.MjData(model)
    real = layout.structure("mjData")
    namespace = {"_fields_": [("_shifted", ctypes.c_double)] + list(real._fields_)}
    if getattr(real, "_anonymous_", None):
        namespace["_anonymous_"] = real._anonymous_
    shifted = type("mjData", (ctypes.Structure,), namespace)
    original = layout.structure
    monkeypatch.setattr(
        layout, "structure", lambda name: shifted if name == "mjData" else original(name)
    )
    with pytest.raises(layout.LayoutError, match=f"MuJoCo {mujoco.__version__}") as err:
        layout.check(model, data)
    assert "mjData.qvel" in str(err.value)
    monkeypatch.undo()
    layout.check(model, data)
