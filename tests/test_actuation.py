"""The actuator forces the plugin computes itself for its solve (engine/actuation.py) are MuJoCo's.

Specification: a fluid run whose plugin computes the actuator forces itself is the run whose
plugin takes them from ``mj_fwdActuation``, to round-off, for every actuator kind it computes
(position and velocity servos, motors, with gears, control and force limits, on slide and hinge
joints) and every integrator; other actuators are left to MuJoCo; and a difference, were one to
arise, is caught at the end of the step: the step is redone with MuJoCo's forces (Euler), or,
for RK4, which cannot be redone, warned about once, and MuJoCo's forces are used from then on.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import controls, kick, plugin_header, row

import mjcf
from hydro_plugin.engine import instance as I
from mjcf import swimmer3
from mjcf.fluid import declare_fluid, tag_fluid_sphere

_SLIDE, _HINGE = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE


def _mechanism(integrator: str = "EULER", kind: str = "covered") -> mujoco.MjModel:
    """Sphere ``a`` on a slide and sphere ``b`` on a hinge arm, each holding a mass on a slide,
    driven by actuators of `kind`: "covered" (a limited position servo with a gear, a motor with
    a force range through a joint-in-parent transmission, a position servo on the hinge, whose
    bias follows the hinge angle), or "filtered" (a servo with first-order activation dynamics,
    which the plugin leaves to MuJoCo)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 2e-4
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    declare_fluid(spec, 1.0, "paper")
    a = spec.worldbody.add_body(name="a", pos=[-2.0, 0, 0])
    a.add_joint(name="xa", type=_SLIDE, axis=[1, 0, 0])
    arm = spec.worldbody.add_body(name="arm", pos=[0.5, -1.5, 0], mass=0.3, ipos=[0.5, 1.0, 0],
                                  inertia=[0.05, 0.05, 0.05], explicitinertial=True)  # fmt: skip
    arm.add_joint(name="swing", type=_HINGE, axis=[0, 0, 1])
    b = arm.add_body(name="b", pos=[1.0, 1.5, 0])
    for body, R in ((a, 1.0), (b, 0.8)):
        body.mass, body.inertia, body.explicitinertial = 1.0, [0.5] * 3, True
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R, 0, 0], contype=0,
                      conaffinity=0)  # fmt: skip
        tag_fluid_sphere(body)
        inner = body.add_body(name=f"mass_{body.name}", mass=0.6, inertia=[0.01] * 3,
                              explicitinertial=True)  # fmt: skip
        inner.add_joint(name=f"xi_{body.name}", type=_SLIDE, axis=[1, 0.3, 0], range=[-0.5, 0.5])
    servo = spec.add_actuator(name="servo_a", target="xi_a", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    motor = spec.add_actuator(name="motor_b", target="xi_b", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    swing = spec.add_actuator(name="swing_v", target="swing", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    if kind == "covered":
        servo.set_to_position(kp=400.0, kv=12.0)
        servo.ctrllimited, servo.ctrlrange = 1, [-0.3, 0.3]
        servo.gear[0] = 1.7
        motor.set_to_motor()
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINTINPARENT
        motor.gear[0] = 2.5
        motor.forcelimited, motor.forcerange = 1, [-0.9, 0.6]
        swing.set_to_position(kp=2.0, kv=3.0)
    else:
        servo.set_to_position(kp=400.0, kv=12.0, timeconst=0.01)
        motor.set_to_motor()
        swing.set_to_velocity(kv=3.0)
    return spec.compile()


def _run(model: mujoco.MjModel, nstep: int, from_mujoco: bool) -> tuple[np.ndarray, np.ndarray]:
    """Rows [time, qpos, qvel] of `nstep` mj_steps with changing controls (amplitude 2: the
    limits act), the plugin taking the actuator forces from mj_fwdActuation or not; and the
    header flags (slow, direct) at the end."""
    data = kick(model, mujoco.MjData(model))
    header = plugin_header(data)
    header[I.H_ACTSLOW] = int(from_mujoco)
    u = 2.5 * controls(model, nstep)
    out = np.empty((nstep, 1 + model.nq + model.nv))
    for k in range(nstep):
        data.ctrl[:] = u[k]
        mujoco.mj_step(model, data)
        out[k] = row(data)
    return out, header[[I.H_ACTSLOW, I.H_ACTDIRECT]].copy()


@pytest.mark.parametrize(
    ("integrator", "clamp"),
    [("EULER", True), ("RK4", True), ("IMPLICITFAST", True), ("IMPLICIT", True), ("EULER", False)],
)
def test_the_plugins_actuator_forces_are_mujocos(integrator: str, clamp: bool) -> None:
    model = _mechanism(integrator)
    if not clamp:
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
    ours, flags = _run(model, 400, from_mujoco=False)
    theirs, _ = _run(model, 400, from_mujoco=True)
    assert list(flags) == [0, 1]  # computed by the plugin throughout, never found different
    scale = np.abs(theirs).max(axis=0) + 1.0
    assert np.abs(ours - theirs).max(axis=0).max() / scale.max() < 1e-13
    assert np.abs(theirs[:, 1:] - theirs[0, 1:]).max() > 0.1  # the mechanism moved


@pytest.mark.parametrize("name", [*mjcf.MODEL_NAMES, "swimmer3"])
def test_shipped_models_compute_their_actuator_forces(name: str) -> None:
    path = swimmer3.path() if name == "swimmer3" else mjcf.path(name)
    model = mujoco.MjModel.from_xml_path(str(path))
    ours, flags = _run(model, 50, from_mujoco=False)
    theirs, _ = _run(model, 50, from_mujoco=True)
    assert list(flags) == [0, 1]
    np.testing.assert_allclose(ours, theirs, rtol=1e-13, atol=1e-13)


def test_actuators_with_dynamics_are_left_to_mujoco() -> None:
    _, flags = _run(_mechanism(kind="filtered"), 5, from_mujoco=False)
    assert list(flags) == [0, 0]


def test_a_control_beyond_mujocos_bound_is_left_to_mujoco(mujoco_warnings) -> None:
    """mj_fwdActuation zeroes every control when one exceeds mjMAXVAL (and warns); the plugin
    then takes MuJoCo's forces, so its solve sees the same zero controls."""
    model = _mechanism()
    forces = []
    for from_mujoco in (False, True):
        data = kick(model, mujoco.MjData(model))
        header = plugin_header(data)
        header[I.H_ACTSLOW] = int(from_mujoco)
        mujoco.mj_forward(model, data)  # the first evaluation, which computes both ways
        data.ctrl[:] = [0.1, 2e10, 0.2]  # the motor's control: unlimited
        mujoco.mj_forward(model, data)
        assert header[I.H_ACTDIRECT] == 0 and np.all(np.isfinite(data.qfrc_fluid))
        forces.append(data.qfrc_fluid.copy())
    np.testing.assert_array_equal(forces[0], forces[1])
    assert mujoco_warnings  # MuJoCo's own warning about the control


class _GainChange:
    """A control callback that changes a servo's gain on its `when`-th call. The plugin calls
    the control callback in its evaluation and MuJoCo again before its actuation, so a change
    on an even call falls between the two: the forces the plugin solved with are not those the
    step integrates, the difference the end of the step must catch."""

    def __init__(self, when: int, gain: float) -> None:
        self.calls, self.when, self.gain = 0, when, gain

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.calls += 1
        if self.calls == self.when:
            model.actuator_gainprm[0, 0] = self.gain
            model.actuator_biasprm[0, 1] = -self.gain


def _steps_with(callback, model, data, u) -> np.ndarray:
    """Rows [time, qpos, qvel] of mj_steps with controls u, the control callback set."""
    rows = []
    mujoco.set_mjcb_control(callback)
    try:
        for k in range(u.shape[0]):
            data.ctrl[:] = u[k]
            mujoco.mj_step(model, data)
            rows.append(row(data))
    finally:
        mujoco.set_mjcb_control(None)
    return np.array(rows)


@pytest.mark.parametrize("integrator", ["EULER", "RK4"])
def test_a_difference_is_redone_or_warned(integrator: str, mujoco_warnings) -> None:
    nstep, gain = 30, 900.0
    model = _mechanism(integrator)
    stages = 4 if integrator == "RK4" else 1
    # in the last evaluation of the second step (the one the end of the step compares; the first
    # evaluation of an mjData computes the forces both ways)
    change = _GainChange(when=2 * stages * 2, gain=gain)
    data = kick(model, mujoco.MjData(model))
    u = 2.5 * controls(model, nstep)
    rows = _steps_with(change, model, data, u)
    header = plugin_header(data)
    assert header[I.H_ACTSLOW] == 1
    # the same run with the new gain set before the second step (the Euler step's evaluation)
    clean_model = _mechanism(integrator)
    clean = kick(clean_model, mujoco.MjData(clean_model))
    expected = []
    for k in range(nstep):
        if k == 1:
            clean_model.actuator_gainprm[0, 0], clean_model.actuator_biasprm[0, 1] = gain, -gain
        clean.ctrl[:] = u[k]
        mujoco.mj_step(clean_model, clean)
        expected.append(row(clean))
    expected = np.array(expected)
    if integrator == "EULER":  # the second step redone with MuJoCo's forces: the clean run
        assert header[I.H_NCALLS] == nstep + 1
        assert not mujoco_warnings
        np.testing.assert_allclose(rows, expected, rtol=1e-12, atol=1e-12)
    else:  # RK4 cannot be redone: said so once, then MuJoCo's forces (as before this check)
        assert header[I.H_NCALLS] == 4 * nstep
        assert header[I.H_ACTDIRECT] == 0
        assert len([w for w in mujoco_warnings if "actuator forces" in w]) == 1
        # the same run with the plugin taking MuJoCo's forces throughout: its solve saw the old
        # gain in that stage too (a change between its evaluation and MuJoCo's actuation)
        model.actuator_gainprm[0, 0], model.actuator_biasprm[0, 1] = 400.0, -400.0
        slow = kick(model, mujoco.MjData(model))
        plugin_header(slow)[I.H_ACTSLOW] = 1
        before = _steps_with(_GainChange(when=2 * stages * 2, gain=gain), model, slow, u)
        np.testing.assert_allclose(rows, before, rtol=1e-12, atol=1e-12)
        assert np.abs(rows[1:] - expected[1:]).max() > 1e-9  # that stage was not the clean run
