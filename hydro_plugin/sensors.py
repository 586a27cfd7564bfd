"""The fluid's force on each sphere, and MuJoCo's force and torque sensors corrected for it.

MuJoCo's ``force`` and ``torque`` sensors miss the fluid's force on the spheres below them
(:mod:`hydro_plugin.sensor_subtrees` says why and which). The plugin applies the generalized force
tau = J^T f (``qfrc_fluid``), f the force on the sphere centres (3n) beyond the ballasts' share:

    f = g - A J q''*,

A and g the inertia and velocity force the plugin adds (:func:`hydro_plugin.inertia.fluid_terms`:
the ballasts' share removed, so A is not positive definite in general) and q''* the acceleration
of the plugin's solve, the one the integrator integrates. A sphere's pressure forces pass through
its centre, so f is all the fluid does to it. Under RK4, and Euler without implicit damping,
q''* is MuJoCo's ``data.qacc`` (checked: J^T f must give back the plugin's tau), from which
MuJoCo also forms cfrc_int. Under Euler's implicit damping and the implicit integrators the two
differ by O(h); then J q''* is recovered from tau, A_q z = G_q - tau (A_q = J^T A J; least
squares), which fixes J^T f exactly, and the components J^T does not see (a sphere's support)
as far as A_q is invertible on the sphere dofs, and a corrected reading there is O(h) off, as
the accelerometers are (README). A sensor above spheres reads, in its site's frame, MuJoCo's
``cfrc_int`` of its body less the spheres' f and the gravity compensation of the bodies below
it, which MuJoCo applies as a generalized force too (and their moments about the site, for a
torque sensor).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin.declaration import FluidModel
from hydro_plugin.engine.readback import evaluations, last_force
from hydro_plugin.inertia import fluid_of, fluid_terms
from hydro_plugin.sensor_subtrees import in_subtree, spheres_below


def _forward(model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel, who: str) -> None:
    """mj_forward at the present state, checked to have evaluated the fluid force."""
    before = evaluations(data, fluid.instance)
    mujoco.mj_forward(model, data)
    if evaluations(data, fluid.instance) == before:
        raise ValueError(
            f"{who}: mj_forward ran without the fluid's force evaluation (springs and dampers "
            f"are both disabled, so MuJoCo skips the passive stage)"
        )


#: J^T f from data.qacc must give back the plugin's tau to this fraction of its scale for
#: data.qacc to be taken as the plugin's acceleration.
SAME_ACCELERATION = 1e-10


def _centre_forces(model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel) -> np.ndarray:
    """f (n, 3) at the state of `data` after an evaluation there (module docstring)."""
    J, _, A, g = fluid_terms(model, data, fluid)
    tau = last_force(data, fluid.instance)
    f = g - A @ (J @ data.qacc)
    scale = np.abs(J.T @ g).max(initial=0.0) + np.abs(tau).max(initial=0.0)
    if np.abs(J.T @ f - tau).max(initial=0.0) <= SAME_ACCELERATION * scale:
        return f.reshape(-1, 3)
    z = np.linalg.lstsq(J.T @ A @ J, J.T @ g - tau, rcond=None)[0]
    return (g - A @ (J @ z)).reshape(-1, 3)


def sphere_forces(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """The fluid's force on each sphere that MuJoCo's bodies do not carry, (n, 3), world frame,
    acting at the centre: f = g - A J q''* beyond the ballasts' share (module docstring), whose
    generalized form J^T f is ``qfrc_fluid``. Runs ``mj_forward`` on `data` first."""
    fluid = fluid_of(model, fluid)
    _forward(model, data, fluid, "sphere_forces")
    return _centre_forces(model, data, fluid)


def _gravity_compensation(model: mujoco.MjModel, data: mujoco.MjData) -> dict[int, np.ndarray]:
    """The gravity compensation force on each body that has one (body_gravcomp), at its centre
    of mass: generalized in MuJoCo (qfrc_gravcomp, or through actuators), so outside cfrc_int
    as the fluid's force is, while the body's weight is inside it (through cacc)."""
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY:
        return {}
    return {
        int(b): -model.body_gravcomp[b] * model.body_mass[b] * model.opt.gravity
        for b in np.flatnonzero(model.body_gravcomp)
    }


def corrected_sensordata(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """``data.sensordata`` at the present state (after ``mj_forward``, which this runs), with
    each force and torque sensor that has fluid spheres below it corrected for the fluid's
    force on them (module docstring) and for the gravity compensation of the bodies below it
    (the ballasts', which cancels their weight, and any given for buoyancy), which MuJoCo also
    applies as a generalized force; the sensor's cutoff applied as MuJoCo applies it. Sensors
    on world-body sites stay MuJoCo's. A delayed or interval-sampled sensor above spheres is
    refused (MuJoCo's history holds its uncorrected readings), and so is gravity compensation
    through actuators (actuatorgravcomp)."""
    fluid = fluid_of(model, fluid)
    bodies = [s.body for s in fluid.spheres]
    below = spheres_below(
        model.sensor_type, model.sensor_objid, model.site_bodyid, model.body_parentid, bodies
    )
    for i in below:
        if model.sensor_delay[i] > 0 or model.sensor_interval[i, 0] > 0:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) or f"#{i}"
            raise ValueError(
                f"corrected_sensordata: sensor '{name}' is delayed or sampled at an interval; "
                f"its readings come from MuJoCo's history, which holds them uncorrected"
            )
    _forward(model, data, fluid, "corrected_sensordata")
    readings = data.sensordata.copy()
    if not below:
        return readings
    mujoco.mj_rnePostConstraint(model, data)
    forces = _centre_forces(model, data, fluid)
    centres = data.geom_xpos[fluid.geoms]
    lifts = _gravity_compensation(model, data)
    through_actuators = np.flatnonzero(model.jnt_actgravcomp)
    if lifts and through_actuators.size:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(through_actuators[0]))
        raise ValueError(
            f"corrected_sensordata: joint '{name}' takes gravity compensation through its "
            f"actuators (actuatorgravcomp), which MuJoCo applies only as far as actuation is "
            f"enabled and the force limits allow; that is not corrected here"
        )
    for i, spheres in below.items():
        site = int(model.sensor_objid[i])
        body = int(model.site_bodyid[site])
        com = data.subtree_com[model.body_rootid[body]]
        spatial = data.cfrc_int[body].copy()  # (torque about com, force), world frame
        external = [(centres[k], forces[k]) for k in spheres] + [
            (data.xipos[b], lift) for b, lift in lifts.items()
            if in_subtree(b, body, model.body_parentid)
        ]  # fmt: skip
        for point, force in external:
            spatial[:3] -= np.cross(point - com, force)
            spatial[3:] -= force
        local = np.zeros(6)
        mujoco.mju_transformSpatial(
            local, spatial, 1, data.site_xpos[site], com, data.site_xmat[site]
        )
        torque = model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TORQUE
        value = local[:3] if torque else local[3:]
        cutoff = model.sensor_cutoff[i]
        if cutoff > 0:
            value = np.clip(value, -cutoff, cutoff)
        adr = model.sensor_adr[i]
        readings[adr : adr + 3] = value
    return readings
