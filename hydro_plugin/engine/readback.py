"""What the plugin's last evaluation left in an mjData's instance buffer, read from Python.

Not linked into the compiled code (access.LINKED_ENGINE_FILES), so it changes no layout key.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np

from hydro_plugin.engine.instance import H_MAGIC, H_NCALLS, H_NV, H_SIZE, MAGIC, S


def _header(data: mujoco.MjData, instance: int) -> tuple[int, np.ndarray]:
    address = int(data.plugin_data[instance])
    header = np.ctypeslib.as_array((ctypes.c_int64 * H_SIZE).from_address(address))
    if header[H_MAGIC] != MAGIC:
        raise RuntimeError(f"plugin instance {instance} of this mjData is not the fluid's")
    return address, header


def evaluations(data: mujoco.MjData, instance: int) -> int:
    """How many times the plugin has evaluated the fluid force on `data`."""
    return int(_header(data, instance)[1][H_NCALLS])


def last_force(data: mujoco.MjData, instance: int) -> np.ndarray:
    """tau (nv,): the fluid force that the plugin's last evaluation on `data` added to
    ``qfrc_passive`` (and ``qfrc_fluid``)."""
    address, header = _header(data, instance)
    start, nv = int(header[S["tau"]]), int(header[H_NV])
    return np.ctypeslib.as_array((ctypes.c_double * nv).from_address(address + 8 * start)).copy()
