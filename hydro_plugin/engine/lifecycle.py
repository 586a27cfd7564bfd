"""The plugin's compiled lifecycle functions: copy, reset, destroy and nstate (mjpPlugin).

``init`` is Python (:mod:`hydro_plugin.engine.instance`); everything that runs when MuJoCo
copies, resets or frees an mjData is compiled, so no Python runs at teardown.
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, njit, types

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel.manybody_state import carry_solution, forget_solution


@cfunc(types.void(types.voidptr, types.voidptr, types.voidptr, types.int32), **x.JIT)
def copy(dest, m, src, instance):
    """mjpPlugin.copy (mj_copyData): the snapshot travels with the copied state, and so does
    the many-body solve's warm start, so that the copy continues the run bit for bit."""
    dbuf = x.buffer(dest, instance)
    sbuf = x.buffer(src, instance)
    dh = carray(capi.voidptr(dbuf), I.H_SIZE, np.int64)
    sh = carray(capi.voidptr(sbuf), I.H_SIZE, np.int64)
    dh[I.H_SNAP] = sh[I.H_SNAP]
    start = sh[x.S_SNAP_CTRL]
    stop = sh[x.S_SNAP_TIME] + 1
    x.f64s(dbuf + 8 * start, stop - start)[:] = x.f64s(sbuf + 8 * start, stop - start)
    if sh[I.H_DEGREE] != 0:
        carry_solution(x.whole(sbuf, sh, x.S_MANYBODY), x.whole(dbuf, dh, x.S_MANYBODY))


@cfunc(types.void(types.voidptr, types.voidptr, types.voidptr, types.int32), **x.JIT)
def reset(m, plugin_state, plugin_data, instance):
    """mjpPlugin.reset (mj_resetData): forget the snapshot and the many-body solve's warm
    start, so that the run from the reset data is that of a new mjData bit for bit."""
    h = carray(plugin_data, I.H_SIZE, np.int64)
    if h[I.H_DEGREE] != 0:
        forget_solution(x.whole(capi.address_of(plugin_data), h, x.S_MANYBODY))
    h[I.H_SNAP] = 0
    h[I.H_REDO] = 0
    h[I.H_FAILED] = 0
    h[I.H_JREADY] = 0  # the centre Jacobian is computed again (after a change of the model)
    h[I.H_JSREADY] = 0
    h[I.H_WREADY] = 0  # and so are the fixed-W solve's Q and T (engine/fixed_solve.py)


@cfunc(types.void(types.voidptr, types.int32), **x.JIT)
def destroy(d, instance):
    """mjpPlugin.destroy: free the instance buffer with mju_free (no Python involved)."""
    plugin_data = x.i64(capi.address_of(d) + x.i64(x.offset_address()))
    slot = carray(capi.voidptr(plugin_data + 8 * instance), 1, np.int64)
    buf = slot[0]
    if buf != 0:
        h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
        slot[0] = 0
        capi.call_one(h[x.F_FREE], capi.voidptr(buf))


@cfunc(types.int32(types.voidptr, types.int32), **x.JIT)
def nstate(m, instance):
    """mjpPlugin.nstate: the fluid has no state of its own (it is a function of q and q')."""
    return 0


@njit(**x.JIT)
def compiled_layout_key():
    """access.LAYOUT_KEY as it was when this module's compiled code was made."""
    return x.LAYOUT_KEY
