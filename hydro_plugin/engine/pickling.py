"""Pickling an MjData of a fluid model: the unpickled data gets its own plugin buffer.

The bindings' MjData unpickler makes an mjData (MuJoCo calls the plugin's ``init``, which gives
it a buffer) and then overwrites every array of it with the pickled bytes, ``plugin_data``
included: the copy would point at the original's buffer (freed twice), or, unpickled in another
process, at nothing. :func:`register` installs a reducer (``copyreg``) for ``mujoco.MjData``
that unpickles as the bindings do and then puts back the buffer ``init`` gave the new data
(remembered per thread, see :func:`remember`). What mj_copyData carries besides
(engine/lifecycle.py: the snapshot of the last evaluation's inputs, and the many-body solve's
kept solutions, kernel/manybody_state.py) travels with the pickle too, so an unpickled mjData
continues a run bit for bit. Data of models without the plugin pickle exactly as before.
"""

from __future__ import annotations

import copyreg
import ctypes
import threading

import mujoco
import numpy as np

_recent = threading.local()


def remember(data_address: int, instance: int, buffer: int) -> None:
    """Called by ``init``: the buffer it made for (data, instance), kept for this thread only
    until the next mjData is made here."""
    last = getattr(_recent, "buffers", None)
    if last is None or last[0] != data_address:
        last = _recent.buffers = (data_address, {})
    last[1][instance] = buffer


def _ours(model: mujoco.MjModel) -> list[int]:
    from hydro_plugin.declaration import ModelView, instances

    return instances(ModelView(model._address)) if model.nplugin else []


def _sections(data: mujoco.MjData, instance: int) -> tuple | None:
    """(header, snapshot, many-body scratch) of the instance's buffer, as arrays over it (the
    scratch None where the model has no many-body solve; init lays out every section, also
    for a declaration it refused); None for a buffer that is not the fluid's."""
    from hydro_plugin.engine.instance import H_DEGREE, H_MAGIC, H_SIZE, MAGIC, S

    address = int(data.plugin_data[instance])
    header = np.ctypeslib.as_array((ctypes.c_int64 * H_SIZE).from_address(address))
    if header[H_MAGIC] != MAGIC:
        return None

    def words(name: str, stop: int) -> np.ndarray:
        start = int(header[S[name]])
        return np.ctypeslib.as_array((ctypes.c_double * (stop - start)).from_address(
            address + 8 * start))  # fmt: skip

    snapshot = words("snap_ctrl", int(header[S["snap_time"]]) + 1)
    manybody = None
    if header[H_DEGREE] != 0:
        manybody = words("manybody", int(header[S["manybody"] + 1]))
    return header, snapshot, manybody


def _kept(data: mujoco.MjData) -> dict:
    """Per instance: what lifecycle.copy carries, as plain values (flag, snapshot, solutions)."""
    from hydro_plugin.engine.instance import H_SNAP
    from hydro_plugin.kernel.manybody_state import saved_solution

    out = {}
    for instance in _ours(data.model):
        parts = _sections(data, instance)
        if parts is not None:
            header, snapshot, manybody = parts
            saved = saved_solution(manybody) if manybody is not None else np.zeros(0)
            out[instance] = (int(header[H_SNAP]), snapshot.copy(), saved)
    return out


def _restore(data: mujoco.MjData, kept: dict) -> None:
    from hydro_plugin.engine.instance import H_SNAP
    from hydro_plugin.kernel.manybody_state import restore_solution

    for instance, (flag, saved_snapshot, saved) in kept.items():
        parts = _sections(data, instance)
        if parts is None or parts[1].shape != saved_snapshot.shape:
            continue  # (another layout: the next evaluation starts afresh, as it may)
        header, snapshot, manybody = parts
        snapshot[:] = saved_snapshot
        header[H_SNAP] = flag
        if manybody is not None:
            restore_solution(manybody, saved)


def _rebuild(state: bytes, kept: dict | None = None) -> mujoco.MjData:
    data = mujoco.MjData.__new__(mujoco.MjData)
    data.__setstate__(state)
    last = getattr(_recent, "buffers", None)
    for instance in _ours(data.model):
        if last is None or last[0] != data._address or instance not in last[1]:
            raise RuntimeError("unpickling lost the fluid plugin's buffer of the new MjData")
        data.plugin_data[instance] = last[1][instance]
    _recent.buffers = None
    _restore(data, kept or {})
    return data


def _reduce(data: mujoco.MjData) -> tuple:
    return _rebuild, (data.__getstate__(), _kept(data))


def register() -> None:
    """Use :func:`_reduce` for every ``mujoco.MjData`` (idempotent)."""
    copyreg.pickle(mujoco.MjData, _reduce)


__all__ = ["register", "remember"]
