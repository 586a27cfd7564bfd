"""Pickling an MjData of a fluid model: the unpickled data gets its own plugin buffer.

The bindings' MjData unpickler makes an mjData (MuJoCo calls the plugin's ``init``, which gives
it a buffer) and then overwrites every array of it with the pickled bytes, ``plugin_data``
included: the copy would point at the original's buffer (freed twice), or, unpickled in another
process, at nothing. :func:`register` installs a reducer (``copyreg``) for ``mujoco.MjData``
that unpickles as the bindings do and then puts back the buffer ``init`` gave the new data
(remembered per thread, see :func:`remember`). Data of models without the plugin pickle exactly
as before.
"""

from __future__ import annotations

import copyreg
import threading

import mujoco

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


def _rebuild(state: bytes) -> mujoco.MjData:
    data = mujoco.MjData.__new__(mujoco.MjData)
    data.__setstate__(state)
    last = getattr(_recent, "buffers", None)
    for instance in _ours(data.model):
        if last is None or last[0] != data._address or instance not in last[1]:
            raise RuntimeError("unpickling lost the fluid plugin's buffer of the new MjData")
        data.plugin_data[instance] = last[1][instance]
    _recent.buffers = None
    return data


def _reduce(data: mujoco.MjData) -> tuple:
    return _rebuild, (data.__getstate__(),)


def register() -> None:
    """Use :func:`_reduce` for every ``mujoco.MjData`` (idempotent)."""
    copyreg.pickle(mujoco.MjData, _reduce)


__all__ = ["register", "remember"]
