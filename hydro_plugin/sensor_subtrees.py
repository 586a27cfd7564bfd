"""Which of MuJoCo's force and torque sensors have fluid spheres below them (model structure only).

A ``force`` or ``torque`` sensor reads ``cfrc_int`` of its site's body: the interaction force
between that body's subtree and its parent, which ``mj_rnePostConstraint`` forms from the
subtree's accelerations less the external forces MuJoCo knows (``xfrc_applied``, contacts,
equality constraints). The fluid's force reaches MuJoCo as a generalized force
(``qfrc_passive``), which that sum does not hold, so a sensor whose body's subtree holds a fluid
sphere misses the fluid's force on that sphere (all but the ballast's share, which MuJoCo carries
as a body). :mod:`hydro_plugin.sensors` gives the corrected readings. No other sensor type reads
``cfrc_int``: accelerometers and frame accelerations are kinematic.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

#: The sensor types that read cfrc_int.
FORCE_TYPES = (int(mujoco.mjtSensor.mjSENS_FORCE), int(mujoco.mjtSensor.mjSENS_TORQUE))


def in_subtree(body: int, top: int, parent: np.ndarray) -> bool:
    """Whether `body` is `top` or one of its descendants."""
    while True:
        if body == top:
            return True
        if body <= 0:
            return False
        body = int(parent[body])


def spheres_below(
    sensor_type: np.ndarray,
    sensor_objid: np.ndarray,
    site_bodyid: np.ndarray,
    body_parentid: np.ndarray,
    sphere_bodies: Sequence[int],
) -> dict[int, list[int]]:
    """For each force or torque sensor whose site's body has fluid spheres in its subtree (the
    body itself included; not the world body, which has no parent): the indices of those
    spheres in `sphere_bodies`."""
    below: dict[int, list[int]] = {}
    for i, kind in enumerate(sensor_type):
        if int(kind) not in FORCE_TYPES:
            continue
        top = int(site_bodyid[int(sensor_objid[i])])
        if top == 0:  # a world-body site: MuJoCo's cfrc_int[0] has no parent to read
            continue
        spheres = [
            k for k, b in enumerate(sphere_bodies) if in_subtree(int(b), top, body_parentid)
        ]
        if spheres:
            below[i] = spheres
    return below


def warning_text(sensors: Sequence[tuple[str, Sequence[str]]]) -> str:
    """The load-time warning: (sensor name, names of the fluid spheres below it) per sensor."""
    listed = "; ".join(
        f"'{sensor}' above " + ", ".join(f"'{s}'" for s in spheres) for sensor, spheres in sensors
    )
    return (
        f"force/torque sensors with fluid spheres in their body's subtree ({listed}): MuJoCo's "
        f"readings miss the fluid's force on those spheres, and under gravity the gravity "
        f"compensation below them (the ballasts' weightlessness, any buoyancy given by "
        f"gravcomp): both are generalized forces, which MuJoCo's cfrc_int does not hold; read "
        f"hydro_plugin.sensors.corrected_sensordata(model, data)"
    )
