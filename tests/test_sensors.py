"""MuJoCo's force and torque sensors above fluid spheres, and their corrected readings
(hydro_plugin.sensors): a free joint transmits nothing, a support transmits what changes the
momentum of bodies and fluid together, and sensors with no sphere below are MuJoCo's own."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest

import hydro_plugin  # noqa: F401  (registers the plugin)
from hydro_plugin import sensors, state
from mjcf import builder, fluid
from mjcf.swarm import swarm_spec

FORCE, TORQUE = mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE


def add_sensors(spec: mujoco.MjSpec, body: str, pos=(0.3, 0.1, -0.2), quat=(1, 0, 0, 0)) -> None:
    """A site on `body` (off its origin, turned) with a force and a torque sensor."""
    spec.body(body).add_site(name=f"at_{body}", pos=list(pos), quat=list(quat))
    for kind, name in ((FORCE, "force"), (TORQUE, "torque")):
        spec.add_sensor(
            name=f"{name}_{body}", type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"at_{body}",
        )  # fmt: skip


def compiled_quietly(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The model of `spec` and an mjData, without the load warnings (tested elsewhere)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        model = spec.compile()
        return model, mujoco.MjData(model)


def readings(model: mujoco.MjModel, data: mujoco.MjData, name: str, corrected: np.ndarray):
    sensor = model.sensor(name)
    adr = int(sensor.adr[0])
    return data.sensordata[adr : adr + 3].copy(), corrected[adr : adr + 3]


@pytest.mark.parametrize(
    ("integrator", "variant", "gravity"),
    [("RK4", "paper", 0.0), ("EULER", "paper", 0.0), ("IMPLICITFAST", "paper", 0.0),
     ("RK4", "exact", 0.0), ("EULER", "exact", 0.0), ("IMPLICITFAST", "exact", 0.0),
     ("RK4", "paper", -9.81), ("EULER", "exact", -9.81)],
)  # fmt: skip
def test_a_free_joint_transmits_no_force_or_torque(
    integrator: str, variant: str, gravity: float
) -> None:
    """Three free spheres whose internal masses are driven, coupled through the fluid: nothing
    acts on a sphere's rigid body from its parent (the world, through a free joint), so the
    corrected force and torque at a site on it read zero, under every integrator (the servos'
    damping makes Euler's and implicitfast's W differ from M), and in free fall, where the
    ballasts are weightless (their gravity compensation, outside cfrc_int too). MuJoCo's own
    readings do not."""
    spec = swarm_spec(3, variant=variant)
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    spec.option.gravity = [0.0, 0.0, gravity]
    for k in range(3):
        add_sensors(spec, f"sphere{k}", quat=(0.9, 0.1, 0.3, 0.2))
    with pytest.warns(RuntimeWarning, match="'force_sphere0' above 'sphere0'"):
        model = spec.compile()
        data = mujoco.MjData(model)
    data.qvel[:] = np.random.default_rng(0).normal(size=model.nv)
    data.ctrl[:] = 0.5
    mujoco.mj_step(model, data, 50)
    corrected = sensors.corrected_sensordata(model, data)
    for k in range(3):
        for name in (f"force_sphere{k}", f"torque_sphere{k}"):
            raw, fixed = readings(model, data, name, corrected)
            assert np.abs(raw).max() > 1e-3  # MuJoCo misses the fluid's force
            np.testing.assert_allclose(fixed, 0.0, atol=1e-12 * (1 + np.abs(raw).max()))


def held_and_free(limit: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A sphere on a slide along y (at a joint limit if `limit`), beside a free sphere at
    (2.6, 0.3, 0) whose internal mass is pushed along x; sensors on both the held sphere and
    the free sphere's internal mass; RK4, timestep 1e-4."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = 1e-4
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    fluid.declare_fluid(spec, 1.0)
    held = spec.worldbody.add_body(name="held", mass=1.0, ipos=[0, 0, 0], inertia=[0.4] * 3,
                                   explicitinertial=True)  # fmt: skip
    rail = held.add_joint(name="rail", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    if limit:
        rail.range = [-1e-3, 1e-3]
        rail.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    free = spec.worldbody.add_body(name="free", pos=[2.6, 0.3, 0.0], mass=1.0, ipos=[0, 0, 0],
                                   inertia=[0.4] * 3, explicitinertial=True)  # fmt: skip
    free.add_freejoint(name="float")
    inner = free.add_body(name="inner", mass=2.0, ipos=[0, 0, 0], inertia=[0.01] * 3,
                          explicitinertial=True)  # fmt: skip
    inner.add_joint(name="xi", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    for body in (held, free):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0], contype=0, conaffinity=0)
        fluid.tag_fluid_sphere(body)
        builder.add_ballast(body, 1.0, 1.0)
    spec.add_actuator(name="drive", target="xi", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    add_sensors(spec, "held", pos=(0.0, 0.0, 0.0))
    add_sensors(spec, "inner")  # nothing fluid below it: MuJoCo's own reading
    model, data = compiled_quietly(spec)  # (it warns of the sensors above 'held')
    data.qvel[:] = [0.4, 0.3, -0.2, 0.1, 0.2, 0.3, -0.1, 0.5]
    data.ctrl[:] = 3.0
    return model, data


@pytest.mark.parametrize(("limit", "rtol"), [(False, 1e-6), (True, 1e-4)], ids=["free", "limit"])
def test_a_support_transmits_the_change_of_momentum_of_bodies_and_fluid(
    limit: bool, rtol: float
) -> None:
    """The only external force on bodies and fluid together is the held sphere's support (its
    slide, and its limit once the sphere presses on it: a stiff constraint force, 4e4 here), so
    the corrected force sensor on the held sphere reads d/dt of their total linear momentum
    (bodies plus fluid impulse, hydro_plugin.state.linear_momentum; central differences of RK4
    steps, limited by the stiff limit's dynamics there). MuJoCo's reading sees the sphere's own
    motion alone, and misses the fluid's push along the line of centres."""
    model, data = held_and_free(limit)
    mujoco.mj_step(model, data, 200 if limit else 20)
    h = model.opt.timestep
    before = state.linear_momentum(model, data)
    mujoco.mj_step(model, data)
    corrected = sensors.corrected_sensordata(model, data)
    assert (data.nefc > 0) == limit
    raw, support = readings(model, data, "force_held", corrected)
    raw_inner, fixed_inner = readings(model, data, "force_inner", corrected)
    mujoco.mj_step(model, data)
    rate = (state.linear_momentum(model, data) - before) / (2 * h)
    assert abs(rate[0]) > 5e-3  # the fluid pushes the held sphere along the line of centres
    np.testing.assert_allclose(support, rate, rtol=0, atol=rtol * np.abs(rate).max())
    np.testing.assert_allclose(support[0], rate[0], rtol=1e-5)
    assert raw[0] == 0.0  # (MuJoCo: no acceleration along x, no force)
    np.testing.assert_array_equal(fixed_inner, raw_inner)


@pytest.mark.parametrize("integrator", ["IMPLICITFAST", "EULER"])
def test_under_implicit_damping_a_support_reads_the_momentum_change_to_first_order_in_h(
    integrator: str,
) -> None:
    """With damping on the held sphere's rail and on the inner mass (forces within the joint and
    within the system, so the support is still the only external force), Euler's implicit
    damping and implicitfast make MuJoCo's accelerations differ from the plugin's by O(h) (the
    README's limit): the corrected support reading converges to d/dt of the momentum of bodies
    and fluid at first order, its error halving with h (5.0e-3, 2.5e-3, 1.3e-3, 6.3e-4 of it
    at h = 2, 1, 0.5, 0.25 ms)."""
    errors = []
    for h in (1e-3, 5e-4, 2.5e-4):
        model, data = held_and_free(False)
        model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
        model.opt.timestep = h
        for joint in ("rail", "xi"):
            model.dof_damping[model.joint(joint).dofadr[0]] = 2.0
        mujoco.mj_step(model, data, int(round(0.02 / h)))
        before = state.linear_momentum(model, data)
        mujoco.mj_step(model, data)
        support = readings(model, data, "force_held", sensors.corrected_sensordata(model, data))[1]
        mujoco.mj_step(model, data)
        rate = (state.linear_momentum(model, data) - before) / (2 * h)
        errors.append(np.abs(support - rate).max() / np.abs(rate).max())
    print(integrator, " ".join(f"{e:.2e}" for e in errors))
    assert errors[-1] < 1e-3
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert coarse / fine == pytest.approx(2.0, rel=0.05)


def test_a_delayed_sensor_above_a_sphere_is_refused() -> None:
    spec = swarm_spec(2)
    add_sensors(spec, "sphere0")
    spec.sensor("force_sphere0").delay = 0.01
    spec.sensor("force_sphere0").nsample = 5
    model, data = compiled_quietly(spec)
    with pytest.raises(ValueError, match="sensor 'force_sphere0' is delayed"):
        sensors.corrected_sensordata(model, data)


def test_no_warning_without_spheres_below_a_sensor() -> None:
    """A sensor on an internal mass (the sphere is its parent, not below it), one on a world
    site (no parent: MuJoCo's reading), and one above a lone sphere whose ballast carries all of
    its added mass (the plugin adds no force): no warning, and MuJoCo's own readings."""
    spec = swarm_spec(2)
    add_sensors(spec, "mass0")
    add_sensors(spec, "world")
    lone = swarm_spec(1)
    add_sensors(lone, "sphere0")
    for made in (spec, lone):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            model = made.compile()
            data = mujoco.MjData(model)
            data.qvel[:] = 0.3
            readings = sensors.corrected_sensordata(model, data)
        np.testing.assert_array_equal(readings, data.sensordata)


def test_the_readers_do_not_warn_again() -> None:
    """The load warning is given when the mjData is made; reading the corrected sensors under
    warnings-as-errors then works."""
    spec = swarm_spec(2)
    add_sensors(spec, "sphere0")
    with pytest.warns(RuntimeWarning, match="force_sphere0"):
        model = spec.compile()
        data = mujoco.MjData(model)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sensors.corrected_sensordata(model, data)
        sensors.sphere_forces(model, data)
        state.linear_momentum(model, data)


def test_a_lone_ballasted_sphere_under_gravity_still_warns() -> None:
    """One sphere whose ballast holds all its added mass gets no force from the plugin, but
    under gravity its ballast's gravity compensation is missing from MuJoCo's reading: the
    model warns, and in free fall the corrected force is zero where MuJoCo reads the ballast's
    weight."""
    spec = swarm_spec(1)
    spec.option.gravity = [0.0, 0.0, -9.81]
    add_sensors(spec, "sphere0")
    with pytest.warns(RuntimeWarning, match="'force_sphere0' above 'sphere0'.*gravity"):
        model = spec.compile()
        data = mujoco.MjData(model)
    corrected = sensors.corrected_sensordata(model, data)
    raw, fixed = readings(model, data, "force_sphere0", corrected)
    ballast = model.body_mass[model.body_gravcomp > 0].sum()
    np.testing.assert_allclose(np.linalg.norm(raw), ballast * 9.81, rtol=1e-9)
    np.testing.assert_allclose(fixed, 0.0, atol=1e-9)


def test_gravity_compensation_through_actuators_is_refused_by_the_correction() -> None:
    """MuJoCo applies actuator-routed gravity compensation only as far as actuation is enabled
    and the force limits allow, which the correction does not follow: refused, naming the
    joint."""
    spec = swarm_spec(1)
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.joint("free0").actgravcomp = True
    add_sensors(spec, "sphere0")
    model, data = compiled_quietly(spec)
    with pytest.raises(ValueError, match="joint 'free0' takes gravity compensation through"):
        sensors.corrected_sensordata(model, data)
