"""The fluid's force on each sphere, and MuJoCo's force and torque sensors corrected for it.

MuJoCo's ``force`` and ``torque`` sensors miss the fluid's force on the spheres below them
(:mod:`hydro_plugin.sensor_subtrees` says why and which). The plugin applies the generalized force
tau = J^T f (``qfrc_fluid``), f the force on the sphere centres (3n) beyond the ballasts' share:

    f = g - A J q''*,

A and g the inertia and velocity force the plugin adds (:func:`hydro_plugin.inertia.fluid_terms`)
and q''* the acceleration of the plugin's solve. A sphere's pressure forces pass through its
centre, so f is all the fluid does to it. Where J has fewer than 3n independent rows (a sphere
on a slide) J^T f does not determine f, but J q''* does: A_q z = G_q - tau (A_q = J^T A J) has
solutions, and every one gives the same J z = J q''*, since z^T A_q z = (J z)^T A (J z) and A is
positive definite. So f is read back from the tau of the plugin's evaluation at the present
state, and a sensor above spheres reads, in its site's frame, MuJoCo's ``cfrc_int`` of its body
less the spheres' f (and its moment about the site, for a torque sensor).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin.declaration import FluidModel
from hydro_plugin.engine.readback import evaluations, last_force
from hydro_plugin.inertia import fluid_of, fluid_terms
from hydro_plugin.sensor_subtrees import spheres_below


def _forward(model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel, who: str) -> None:
    """mj_forward at the present state, checked to have evaluated the fluid force."""
    before = evaluations(data, fluid.instance)
    mujoco.mj_forward(model, data)
    if evaluations(data, fluid.instance) == before:
        raise ValueError(
            f"{who}: mj_forward ran without the fluid's force evaluation (springs and dampers "
            f"are both disabled, so MuJoCo skips the passive stage)"
        )


def _centre_forces(model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel) -> np.ndarray:
    """f (n, 3) from the last evaluation's tau, at the state of `data` (module docstring)."""
    J, _, A, g = fluid_terms(model, data, fluid)
    A_q = J.T @ A @ J
    z = np.linalg.lstsq(A_q, J.T @ g - last_force(data, fluid.instance), rcond=None)[0]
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


def corrected_sensordata(
    model: mujoco.MjModel, data: mujoco.MjData, fluid: FluidModel | None = None
) -> np.ndarray:
    """``data.sensordata`` at the present state (after ``mj_forward``, which this runs), with
    each force and torque sensor that has fluid spheres below it corrected for the fluid's
    force on them (module docstring; the sensor's cutoff applied as MuJoCo applies it). A
    delayed or interval-sampled such sensor is refused: MuJoCo's history holds its uncorrected
    readings."""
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
    for i, spheres in below.items():
        site = int(model.sensor_objid[i])
        body = int(model.site_bodyid[site])
        com = data.subtree_com[model.body_rootid[body]]
        spatial = data.cfrc_int[body].copy()  # (torque about com, force), world frame
        for k in spheres:
            spatial[:3] -= np.cross(centres[k] - com, forces[k])
            spatial[3:] -= forces[k]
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
