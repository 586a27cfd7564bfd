"""Fault injection: every bad state, in every way MuJoCo can be driven, ends in a clear outcome.

Faults (each names its culprit): non-finite qvel, ctrl, qfrc_applied or xfrc_applied,
coincident sphere centres, spheres driven through each other, an unsupported integrator.
Entry points: ``mj_forward``, ``mj_step``, a dm_control ``Physics.step``, a threaded
``mujoco.rollout`` (2 threads) and ``mujoco.batch.Batch``. The outcome must be one of

- an exception whose message names the culprit (Python thread; per simulation in a batch);
- in a threaded rollout (where an error would end the process): only that trajectory ends, in
  NaN, and the others equal a clean run;
- MuJoCo's own guard (bad qvel/qpos in ``mj_step``: a warning and a reset, counted in
  ``d.warning``), never a quiet continuation with a wrong fluid force.

No case may crash the process or hang; the suite runs in this process.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest
from mujoco import batch, rollout

import mjcf

FAULTS = {
    "qvel": ("qvel", lambda m, d: d.qvel.__setitem__(m.joint("x2").dofadr[0], np.nan), "x2"),
    "ctrl": ("ctrl", lambda m, d: d.ctrl.__setitem__(1, np.inf), "servo_xi2"),
    "qfrc_applied": (
        "qfrc_applied",
        lambda m, d: d.qfrc_applied.__setitem__(m.joint("x1").dofadr[0], np.nan),
        "x1",
    ),
    "xfrc_applied": (
        "xfrc_applied",
        lambda m, d: d.xfrc_applied.__setitem__((m.body("sphere2").id, 0), np.nan),
        "sphere2",
    ),
    "coincident": (
        "coincident",
        lambda m, d: d.qpos.__setitem__(
            [m.joint("x1").qposadr[0], m.joint("x2").qposadr[0]], [0.0, 0.0]
        ),
        "sphere1",
    ),
    "tunnelling": (
        "overlap",
        lambda m, d: d.qvel.__setitem__(
            [m.joint("x1").dofadr[0], m.joint("x2").dofadr[0]], [800.0, -800.0]
        ),
        "sphere1",
    ),
}
NSTEP = 40


def model() -> mujoco.MjModel:
    return mjcf.load("line")


def started(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    d.ctrl[:] = [0.3, -0.3]
    return d


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("entry", ["mj_forward", "mj_step"])
def test_python_entry_points_raise_naming_the_culprit(fault: str, entry: str) -> None:
    m = model()
    d = started(m)
    word, inject, culprit = FAULTS[fault]
    inject(m, d)
    step = getattr(mujoco, entry)
    if entry == "mj_forward" and fault == "tunnelling":
        pytest.skip("mj_forward does not move the spheres")
    if entry == "mj_step" and fault == "qvel":
        # MuJoCo's own guard comes first: warning, reset, and the run goes on from qpos0
        step(m, d)
        assert d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1
        assert np.isfinite(d.qvel).all()
        return
    with pytest.raises(mujoco.FatalError, match=culprit) as error:
        for _ in range(NSTEP):
            step(m, d)
    assert word.split("_")[0] in str(error.value) or fault in ("coincident", "tunnelling")


@pytest.mark.parametrize("fault", list(FAULTS))
def test_dm_control_physics_raises_naming_the_culprit(fault: str, caplog) -> None:
    """dm_control steps through its own bindings: a plugin failure either raises FatalError
    naming the culprit, or (where MuJoCo errors are not intercepted) is logged naming it and
    counted as MuJoCo's bad-acceleration warning, which dm_control raises as PhysicsError."""
    from dm_control import mujoco as dm_mujoco
    from dm_control.rl.control import PhysicsError

    physics = dm_mujoco.Physics.from_xml_path(str(mjcf.path("line")))
    _, inject, culprit = FAULTS[fault]
    physics.set_control([0.3, -0.3])
    inject(physics.model.ptr, physics.data.ptr)
    with pytest.raises((mujoco.FatalError, PhysicsError)) as error:
        for _ in range(NSTEP):
            physics.step()
    if fault == "qvel":  # MuJoCo's own bad-qvel guard, raised by dm_control
        assert "BADQVEL" in str(error.value) or "BADQPOS" in str(error.value)
    elif fault in ("qfrc_applied", "xfrc_applied"):
        # written after the passive stage (legacy stepping): MuJoCo's bad-qacc guard comes
        # first, and dm_control raises it
        assert "BADQACC" in str(error.value)
    else:
        assert culprit in str(error.value) + caplog.text


def _states(m: mujoco.MjModel, faulty: int, fault: str | None) -> np.ndarray:
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    rows = []
    for k in range(3):
        d = started(m)
        if k == faulty and fault in ("qvel", "coincident", "tunnelling"):
            FAULTS[fault][1](m, d)
        state = np.zeros(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        rows.append(state)
    return np.array(rows)


@pytest.mark.parametrize("fault", ["coincident", "tunnelling", "ctrl"])
def test_threaded_rollout_ends_only_the_faulty_trajectory(fault: str) -> None:
    m = model()
    control = np.tile([0.3, -0.3], (3, NSTEP, 1))
    if fault == "ctrl":
        control[1, 5:, 1] = np.inf
    initial = _states(m, 1, fault)
    clean, _ = rollout.rollout(m, [mujoco.MjData(m) for _ in range(2)], initial[[0, 2]],
                               control[[0, 2]])  # fmt: skip
    state, _ = rollout.rollout(m, [mujoco.MjData(m) for _ in range(2)], initial, control)
    np.testing.assert_array_equal(state[[0, 2]], clean)
    assert not np.isfinite(state[1, -1]).all()  # ended: NaN, or MuJoCo's bad-ctrl freeze


def test_a_failure_found_at_the_step_end_ends_its_own_trajectory_not_the_next() -> None:
    """A trajectory on a model with springs and dampers disabled (MuJoCo then skips the passive
    stage, so the fluid force is never evaluated) fails in the plugin's step check, ``advance``.
    In a rollout worker that failure made the *next* trajectory on the same thread's mjData
    NaN at its first step; now it is this one's: NaN, and the next run as if alone."""
    m = model()
    skipped = copy.copy(m)
    skipped.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SPRING) | int(
        mujoco.mjtDisableBit.mjDSBL_DAMPER
    )
    initial = np.tile(_states(m, -1, None)[0], (4, 1))
    control = np.tile([0.3, -0.3], (4, NSTEP, 1))
    datas = [mujoco.MjData(m) for _ in range(2)]
    # chunks of two: trajectories 0 and 1 run one after the other on one thread's mjData
    state, _ = rollout.rollout([skipped, m, m, m], datas, initial, control, chunk_size=2)
    assert not np.isfinite(state[0, -1]).all()
    assert np.isfinite(state[1:]).all()
    np.testing.assert_array_equal(state[1], state[2])


@pytest.mark.parametrize("fault", ["coincident", "qfrc_applied", "xfrc_applied", "ctrl"])
def test_batch_fails_only_the_faulty_simulation_with_the_message(fault: str) -> None:
    m = model()
    b = batch.Batch(m, 3, nthread=2)
    b.ctrl = np.array([0.3, -0.3])
    field = {"coincident": "qpos", "qfrc_applied": "qfrc_applied", "ctrl": "ctrl",
             "xfrc_applied": "xfrc_applied"}[fault]  # fmt: skip
    values = getattr(b, field).copy()
    if fault == "coincident":
        values[1, [m.joint("x1").qposadr[0], m.joint("x2").qposadr[0]]] = 0.0
    elif fault == "qfrc_applied":
        values[1, m.joint("x1").dofadr[0]] = np.nan
    elif fault == "xfrc_applied":
        values[1, m.body("sphere2").id, 0] = np.nan
    else:
        values[1, 1] = np.inf
    setattr(b, field, values)
    with pytest.raises(batch.SimulationError) as error:
        b.step(nstep=NSTEP)
    assert list(error.value.ids) == [1]
    assert FAULTS[fault][2] in str(error.value) or fault == "ctrl"
    assert np.isfinite(b.qpos[[0, 2]]).all()


def test_exceptions_from_a_python_control_callback_leak_no_mjdata_stack() -> None:
    """The plugin calls the control callback inside its solve; an exception there unwinds the
    step. 3000 of them (the old callback ran out of mjData stack after 15,630) leave the stack
    empty and the data usable."""
    m = model()
    d = started(m)

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        raise RuntimeError("controller failed")

    mujoco.set_mjcb_control(control)
    try:
        for _ in range(3000):
            with pytest.raises(RuntimeError, match="controller failed"):
                mujoco.mj_step(m, d)
    finally:
        mujoco.set_mjcb_control(None)
    assert d.pstack == 0
    mujoco.mj_step(m, d, 10)
    assert np.isfinite(d.qpos).all()


def test_clearing_mujocos_passive_callback_leaves_the_fluid_in_place() -> None:
    m = model()
    first, second = started(m), started(m)
    mujoco.mj_step(m, first, NSTEP)
    mujoco.set_mjcb_passive(None)
    mujoco.mj_step(m, second, NSTEP)
    np.testing.assert_array_equal(first.qpos, second.qpos)
    assert np.abs(second.qfrc_fluid).max() > 0


def test_an_unsupported_integrator_is_named() -> None:
    """Every MuJoCo integrator the coupled solve does not support is refused by its name."""
    supported = {"EULER", "RK4", "IMPLICIT", "IMPLICITFAST"}
    unsupported = [k for k in mujoco.mjtIntegrator.__members__ if k[6:] not in supported]
    assert unsupported, "mujoco 4.1 has mjINT_DISCRETE"
    for name in unsupported:
        m = model()
        m.opt.integrator = getattr(mujoco.mjtIntegrator, name)
        with pytest.raises(mujoco.FatalError, match=rf"integrators, not {name[6:]}:"):
            mujoco.mj_step(m, started(m))


@pytest.mark.parametrize(
    "case", ["EULER", "IMPLICITFAST", "swarm"], ids=["fixed-W", "dense", "sphere-space"]
)
def test_an_inertia_that_is_not_positive_definite_names_the_joint(case: str) -> None:
    """A body whose mass is set to 0 between steps leaves its joint without inertia: the coupled
    solve cannot go on, and the error names that joint."""
    from mjcf.swarm import swarm_spec

    m = swarm_spec(4).compile() if case == "swarm" else model()
    if case != "swarm":
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{case}")
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    joint = "xi1" if case == "swarm" else "xi2"
    m.body_mass[m.joint(joint).bodyid[0]] = 0.0
    if case == "IMPLICITFAST":  # its W = M - h D would hold the servo's damping kv
        m.actuator_biasprm[m.actuator(f"servo_{joint}").id, 2] = 0.0
    with pytest.raises(mujoco.FatalError, match=rf"not positive definite: joint '{joint}' has no"):
        mujoco.mj_step(m, d)
