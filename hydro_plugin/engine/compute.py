"""The engine plugin's compiled functions: compute, advance, copy, reset, destroy, nstate.

``compute`` runs in MuJoCo's passive stage (``mj_passive``, inside ``mj_fwdVelocity``), before the
controls are turned into actuator forces. It does the exact coupled solve of docs/design.md:

1. sphere centres P (their geoms' ``geom_xpos``), the centre Jacobian J (``mj_jac``), V = J q';
2. the kernel's A(P) and g, then A_q = J^T A J and G_q = J^T g;
3. every other smooth force f as MuJoCo is about to sum it: the control callback,
   ``mj_fwdActuation``, ``mj_rne`` (bias), the passive forces summed so far, ``qfrc_applied``
   and ``xfrc_applied``;
4. M_eff as the integrator forms it (``mj_fullM``; Euler adds h diag(dof_damping)), the solve
   (M_eff + A_q) q''* = f + G_q, and tau = G_q - A_q q''*, added to ``qfrc_passive`` and to
   ``qfrc_fluid`` (where users can read the fluid's force).

It also keeps a snapshot of the inputs it used (ctrl, qfrc_applied, xfrc_applied) and of the
state. ``advance`` (end of the step) compares the inputs the step was integrated with against
that snapshot. They differ when the controls were set between the passive stage and actuation,
as with ``mj_step1``/``mj_step2`` (dm_control's legacy stepping): the step then restores the
snapshot state and redoes itself with ``mj_step``, so it is exact. An RK4 model stepped by
``mj_step2`` (which integrates with Euler) is redone the same way. A mismatch that cannot be
redone raises.

Errors call ``mju_error`` with a message from the instance buffer (naming the joint, actuator or
spheres): Python sees ``mujoco.FatalError``; ``mujoco.batch.Batch`` reports it per simulation.
Everything is compiled with numba (``nogil``, cached); the physics is :mod:`hydro_plugin.kernel`.
"""

from __future__ import annotations

import math

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from hydro_plugin.engine import capi, layout
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel import coupled_solve, deepest_overlap, generalized, pair_terms

_JIT = {"nogil": True, "error_model": "numpy", "cache": True}
_EULER = int(mujoco.mjtIntegrator.mjINT_EULER)
_RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)
_DSBL_EULERDAMP = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
_DSBL_DAMPER = int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
_ENBL_SLEEP = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
_FULLPHYSICS = I.FULLPHYSICS
(_F_ACT, _F_RNE, _F_FULLM, _F_APPLYFT, _F_JAC, _F_ERROR, _F_GETSTATE, _F_SETSTATE, _F_STEP,
 _F_FREE, _F_WARNING, _F_TLS) = range(I.H_FUNC, I.H_FUNC + len(capi.FUNCTIONS))  # fmt: skip
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
(_D_QPOS, _D_QVEL, _D_ACT, _D_CTRL, _D_APPLIED, _D_XFRC, _D_XIPOS, _D_GEOM_XPOS, _D_PASSIVE,
 _D_FLUID,
 _D_ACTUATOR, _D_PLUGIN_DATA) = range(I.H_DATA, I.H_DATA + len(layout.DATA_ARRAYS))  # fmt: skip
_M_DAMPING, _M_GEOM_SIZE, _M_TIMESTEP, _M_INTEGRATOR, _M_DISABLE, _M_ENABLE = range(
    I.H_MODEL, I.H_MODEL + 6
)

# section and message indices as plain ints (numba freezes ints, not dicts)
_S_A = I.S["A"]
_S_A_Q = I.S["A_q"]
_S_G_Q = I.S["G_q"]
_S_J = I.S["J"]
_S_M = I.S["M"]
_S_P = I.S["P"]
_S_V = I.S["V"]
_S_BIAS = I.S["bias"]
_S_BODIES = I.S["bodies"]
_S_F = I.S["f"]
_S_G = I.S["g"]
_S_GEOMS = I.S["geoms"]
_S_MESSAGES = I.S["messages"]
_S_QACC = I.S["qacc"]
_S_RADII = I.S["radii"]
_S_RHO = I.S["rho"]
_S_SNAP_APPLIED = I.S["snap_applied"]
_S_SNAP_CTRL = I.S["snap_ctrl"]
_S_SNAP_STATE = I.S["snap_state"]
_S_SNAP_TIME = I.S["snap_time"]
_S_SNAP_XFRC = I.S["snap_xfrc"]
_S_TAU = I.S["tau"]
_S_XFRC = I.S["xfrc"]
_G_INPUTS_CHANGED = I.G["inputs_changed"]
_G_INTEGRATOR_0 = I.G["integrator_0"]
_G_NO_PASSIVE = I.G["no_passive"]
_G_NONFINITE = I.G["nonfinite"]
_G_NOT_PD = I.G["not_pd"]
_G_SLEEP = I.G["sleep"]

# The one number needed before an instance buffer is found: where mjData keeps plugin_data.
# It reaches the compiled code as an external symbol resolved at link time (not a compiled-in
# constant), so the on-disk cache stays valid across MuJoCo versions.
_SYMBOL = "coupled_spheres_plugin_data_offset_v1"
_PLUGIN_DATA_OFFSET = np.array([layout.offset("mjData", "plugin_data")], dtype=np.int64)
llvm.add_symbol(_SYMBOL, _PLUGIN_DATA_OFFSET.ctypes.data)


@intrinsic
def _offset_address(typingctx):
    sig = types.int64()

    def codegen(context, builder, signature, args):
        module = builder.module
        symbol = module.globals.get(_SYMBOL)
        if symbol is None:
            symbol = ir.GlobalVariable(module, ir.IntType(64), _SYMBOL)
            symbol.linkage = "external"
        return builder.ptrtoint(symbol, ir.IntType(64))

    return sig, codegen


@njit(**_JIT)
def _i64(address):
    return carray(capi.voidptr(address), 1, np.int64)[0]


@njit(**_JIT)
def _i32(address):
    return carray(capi.voidptr(address), 1, np.int32)[0]


@njit(**_JIT)
def _f64(address):
    return carray(capi.voidptr(address), 1, np.float64)[0]


@njit(**_JIT)
def _f64s(address, n):
    return carray(capi.voidptr(address), n, np.float64)


@njit(**_JIT)
def _buffer(d, instance):
    """Address of this instance's buffer in d->plugin_data."""
    plugin_data = _i64(capi.address_of(d) + _i64(_offset_address()))
    return _i64(plugin_data + 8 * instance)


@njit(**_JIT)
def _section(buf, h, name_index, n):
    return _f64s(buf + 8 * h[name_index], n)


@njit(**_JIT)
def _first_nonfinite(x):
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return k
    return -1


@njit(**_JIT)
def _intercepted(h):
    """Whether this thread turns mju_error into an exception (the Python bindings, mujoco.batch)
    rather than MuJoCo's default, which ends the process."""
    swap = h[_F_TLS]
    if swap == 0:
        return True  # a MuJoCo without the override: keep its own behaviour
    handler = capi.call_swap(swap, capi.voidptr(0))
    capi.call_swap(swap, handler)
    return capi.address_of(handler) != 0


@njit(**_JIT)
def _fail(d, buf, h, row):
    """Report message row `row` as this simulation's failure.

    Where the thread intercepts MuJoCo errors, ``mju_error`` (a Python exception; a
    per-simulation error in mujoco.batch): it does not return. Elsewhere (a worker thread of a
    threaded ``mujoco.rollout``), ``mju_error`` would end the process, so the failure is printed
    with ``mju_warning``, counted as MuJoCo's bad-acceleration warning (which ends that rollout's
    trajectory), and ``advance`` sets the state to NaN: the other simulations go on, and this
    one's rows cannot be mistaken for physics."""
    address = buf + 8 * h[_S_MESSAGES] + I.MSG_WIDTH * row
    if _intercepted(h):
        capi.call_one(h[_F_ERROR], capi.voidptr(address))
        return
    capi.call_one(h[_F_WARNING], capi.voidptr(address))
    h[I.H_FAILED] = row + 1
    warning = capi.address_of(d) + h[I.H_WARNING] + 8 * _BADQACC  # mjWarningStat: lastinfo, number
    stat = carray(capi.voidptr(warning), 2, np.int32)
    stat[0] = row
    stat[1] += 1


@njit(**_JIT)
def _generic(h, name_index):
    return h[I.H_NMSG_ENTITY] + name_index


@njit(**_JIT)
def _evaluate(m, d, buf, h):
    """The fluid force of one evaluation (steps 1-4 of the module docstring)."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    n, nv, nq, nu, nbody = h[I.H_N], h[I.H_NV], h[I.H_NQ], h[I.H_NU], h[I.H_NBODY]
    integrator = _i32(ma + h[_M_INTEGRATOR])
    if integrator != _EULER and integrator != _RK4:
        k = integrator if 0 <= integrator < 4 else 4
        _fail(d, buf, h, _generic(h, _G_INTEGRATOR_0 + k))
        return
    if _i32(ma + h[_M_ENABLE]) & _ENBL_SLEEP:
        _fail(d, buf, h, _generic(h, _G_SLEEP))
        return
    qpos = _f64s(_i64(da + h[_D_QPOS]), nq)
    qvel = _f64s(_i64(da + h[_D_QVEL]), nv)
    bad = _first_nonfinite(qpos)
    if bad >= 0:
        _fail(d, buf, h, bad)
        return
    bad = _first_nonfinite(qvel)
    if bad >= 0:
        _fail(d, buf, h, nq + bad)
        return

    geoms = carray(capi.voidptr(buf + 8 * h[_S_GEOMS]), n, np.int64)
    bodies = carray(capi.voidptr(buf + 8 * h[_S_BODIES]), n, np.int64)
    rho = _f64(buf + 8 * h[_S_RHO])
    P = _section(buf, h, _S_P, 3 * n)
    V = _section(buf, h, _S_V, 3 * n)
    g = _section(buf, h, _S_G, 3 * n)
    A = _section(buf, h, _S_A, 9 * n * n).reshape((3 * n, 3 * n))
    J = _section(buf, h, _S_J, 3 * n * nv).reshape((3 * n, nv))
    A_q = _section(buf, h, _S_A_Q, nv * nv).reshape((nv, nv))
    M = _section(buf, h, _S_M, nv * nv).reshape((nv, nv))
    G_q = _section(buf, h, _S_G_Q, nv)
    bias = _section(buf, h, _S_BIAS, nv)
    f = _section(buf, h, _S_F, nv)
    xfrc = _section(buf, h, _S_XFRC, nv)
    qacc = _section(buf, h, _S_QACC, nv)
    tau = _section(buf, h, _S_TAU, nv)

    # 1. centres, Jacobian, sphere velocities
    geom_xpos_address = _i64(da + h[_D_GEOM_XPOS])
    geom_size = _i64(ma + h[_M_GEOM_SIZE])
    radii = _section(buf, h, _S_RADII, n)
    for s in range(n):
        centre = geom_xpos_address + 24 * geoms[s]
        for k in range(3):
            P[3 * s + k] = _f64(centre + 8 * k)
        radii[s] = _f64(geom_size + 24 * geoms[s])
        row = J[3 * s : 3 * s + 3]
        capi.call_jac(
            h[_F_JAC], m, d, capi.voidptr(row.ctypes.data), capi.voidptr(0),
            capi.voidptr(centre), np.int32(bodies[s]),
        )  # fmt: skip
    for r in range(3 * n):
        acc = 0.0
        for a in range(nv):
            acc += J[r, a] * qvel[a]
        V[r] = acc

    # 2. kernel: A(P), g, and their generalized forms
    npair = n * (n - 1) // 2
    status = pair_terms(rho, h[I.H_VARIANT], radii, P, V, A, g)
    if status >= 0:
        _fail(d, buf, h, nq + nv + nu + status)
        return
    status = deepest_overlap(radii, P)
    if status >= 0:
        _fail(d, buf, h, nq + nv + nu + npair + status)
        return
    generalized(J, A, g, A_q, G_q)

    # 3. every other smooth force
    control = _i64(h[I.H_CONTROL])
    if control != 0:
        capi.call_generic(control, m, d)
    ctrl = _f64s(_i64(da + h[_D_CTRL]), nu)
    bad = _first_nonfinite(ctrl)
    if bad >= 0:
        _fail(d, buf, h, nq + nv + bad)
        return
    capi.call_generic(h[_F_ACT], m, d)
    capi.call_rne(h[_F_RNE], m, d, np.int32(0), capi.voidptr(bias.ctypes.data))
    passive = _f64s(_i64(da + h[_D_PASSIVE]), nv)
    actuator = _f64s(_i64(da + h[_D_ACTUATOR]), nv)
    applied = _f64s(_i64(da + h[_D_APPLIED]), nv)
    bad = _first_nonfinite(applied)
    if bad >= 0:
        _fail(d, buf, h, nq + nv + nu + 2 * npair + bad)
        return
    for a in range(nv):
        f[a] = passive[a] + actuator[a] + applied[a] - bias[a]
    xfrc_address = _i64(da + h[_D_XFRC])
    xfrc_applied = _f64s(xfrc_address, 6 * nbody)
    bad = _first_nonfinite(xfrc_applied)
    if bad >= 0:
        _fail(d, buf, h, nq + nv + nu + 2 * npair + nv + bad // 6)
        return
    xipos = _i64(da + h[_D_XIPOS])
    for body in range(nbody):
        nonzero = False
        for k in range(6):
            if xfrc_applied[6 * body + k] != 0.0:
                nonzero = True
        if nonzero:
            xfrc[:] = 0.0
            capi.call_apply_ft(
                h[_F_APPLYFT], m, d, capi.voidptr(xfrc_address + 48 * body),
                capi.voidptr(xfrc_address + 48 * body + 24), capi.voidptr(xipos + 24 * body),
                np.int32(body), capi.voidptr(xfrc.ctypes.data),
            )  # fmt: skip
            for a in range(nv):
                f[a] += xfrc[a]

    # 4. M_eff, the coupled solve, the fluid force
    capi.call_full_m(h[_F_FULLM], m, d, capi.voidptr(M.ctypes.data))
    disabled = _i32(ma + h[_M_DISABLE])
    if integrator == _EULER and (disabled & (_DSBL_EULERDAMP | _DSBL_DAMPER)) == 0:
        step = _f64(ma + h[_M_TIMESTEP])
        damping = _f64s(_i64(ma + h[_M_DAMPING]), nv)
        for a in range(nv):
            M[a, a] += step * damping[a]
    if not coupled_solve(M, A_q, f, G_q, qacc, tau):
        _fail(d, buf, h, _generic(h, _G_NOT_PD))
        return
    if _first_nonfinite(tau) >= 0:
        _fail(d, buf, h, _generic(h, _G_NONFINITE))
        return
    fluid = _f64s(_i64(da + h[_D_FLUID]), nv)
    for a in range(nv):
        passive[a] += tau[a]
        fluid[a] += tau[a]

    # snapshot of the inputs and the state this evaluation used
    _section(buf, h, _S_SNAP_CTRL, nu)[:] = ctrl
    _section(buf, h, _S_SNAP_APPLIED, nv)[:] = applied
    _section(buf, h, _S_SNAP_XFRC, 6 * nbody)[:] = xfrc_applied
    _section(buf, h, _S_SNAP_TIME, 1)[0] = _f64(da + h[I.H_TIME])
    _state(m, d, buf, h, True)
    h[I.H_SNAP] = 1


@njit(**_JIT)
def _state(m, d, buf, h, save):
    """Save (or restore) the snapshot state: qpos, qvel, act and time, or mjSTATE_FULLPHYSICS."""
    state = _section(buf, h, _S_SNAP_STATE, h[I.H_NSTATE])
    if h[I.H_FULLSNAP]:
        function = h[_F_GETSTATE] if save else h[_F_SETSTATE]
        capi.call_state(function, m, d, capi.voidptr(state.ctypes.data), np.int32(_FULLPHYSICS))
        return
    da = capi.address_of(d)
    nq, nv, na = h[I.H_NQ], h[I.H_NV], h[I.H_NA]
    parts = (
        (_f64s(_i64(da + h[_D_QPOS]), nq), 0),
        (_f64s(_i64(da + h[_D_QVEL]), nv), nq),
        (_f64s(_i64(da + h[_D_ACT]), na), nq + nv),
    )
    for live, start in parts:
        for k in range(live.shape[0]):
            if save:
                state[start + k] = live[k]
            else:
                live[k] = state[start + k]
    if not save:
        _f64s(da + h[I.H_TIME], 1)[0] = _section(buf, h, _S_SNAP_TIME, 1)[0]


@cfunc(types.void(types.voidptr, types.voidptr, types.int32, types.int32), **_JIT)
def compute(m, d, instance, capability):
    """mjpPlugin.compute: the fluid force, added to qfrc_passive and qfrc_fluid."""
    buf = _buffer(d, instance)
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    h[I.H_NCALLS] += 1
    if h[I.H_STATUS] >= 0:
        _fail(d, buf, h, h[I.H_STATUS])
        return
    _evaluate(m, d, buf, h)


@njit(**_JIT)
def _inputs_changed(d, buf, h):
    da = capi.address_of(d)
    nu, nv, nbody = h[I.H_NU], h[I.H_NV], h[I.H_NBODY]
    pairs = (
        (_f64s(_i64(da + h[_D_CTRL]), nu), _section(buf, h, _S_SNAP_CTRL, nu)),
        (_f64s(_i64(da + h[_D_APPLIED]), nv), _section(buf, h, _S_SNAP_APPLIED, nv)),
    )
    for now, then in pairs:
        for k in range(now.shape[0]):
            if now[k] != then[k]:
                return True
    now = _f64s(_i64(da + h[_D_XFRC]), 6 * nbody)
    then = _section(buf, h, _S_SNAP_XFRC, 6 * nbody)
    for k in range(now.shape[0]):
        if now[k] != then[k]:
            return True
    return False


@cfunc(types.void(types.voidptr, types.voidptr, types.int32), **_JIT)
def advance(m, d, instance):
    """mjpPlugin.advance (end of each step): redo the step if its inputs changed after compute."""
    buf = _buffer(d, instance)
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    if h[I.H_FAILED] != 0:
        da = capi.address_of(d)
        _f64s(_i64(da + h[_D_QPOS]), h[I.H_NQ])[:] = np.nan
        _f64s(_i64(da + h[_D_QVEL]), h[I.H_NV])[:] = np.nan
        h[I.H_FAILED] = 0
        h[I.H_SNAP] = 0
        return
    if h[I.H_STATUS] >= 0:
        return
    if h[I.H_SNAP] == 0:
        _fail(d, buf, h, _generic(h, _G_NO_PASSIVE))
        return
    ma = capi.address_of(m)
    da = capi.address_of(d)
    step = _f64(ma + h[_M_TIMESTEP])
    now = _f64(da + h[I.H_TIME])
    at_start = _section(buf, h, _S_SNAP_TIME, 1)[0] < now - 0.5 * step
    rk4_by_euler = _i32(ma + h[_M_INTEGRATOR]) == _RK4 and at_start
    changed = _inputs_changed(d, buf, h)
    h[I.H_SNAP] = 0
    if not (changed or rk4_by_euler):
        return
    if h[I.H_REDO] != 0 or not at_start:
        _fail(d, buf, h, _generic(h, _G_INPUTS_CHANGED))
        return
    # the step was integrated with a force computed for other inputs: redo it exactly
    _state(m, d, buf, h, False)
    h[I.H_REDO] = 1
    capi.call_generic(h[_F_STEP], m, d)
    h[I.H_REDO] = 0


@cfunc(types.void(types.voidptr, types.voidptr, types.voidptr, types.int32), **_JIT)
def copy(dest, m, src, instance):
    """mjpPlugin.copy (mj_copyData): the snapshot travels with the copied state."""
    dbuf = _buffer(dest, instance)
    sbuf = _buffer(src, instance)
    dh = carray(capi.voidptr(dbuf), I.H_SIZE, np.int64)
    sh = carray(capi.voidptr(sbuf), I.H_SIZE, np.int64)
    dh[I.H_SNAP] = sh[I.H_SNAP]
    start = sh[_S_SNAP_CTRL]
    stop = sh[_S_SNAP_TIME] + 1
    _f64s(dbuf + 8 * start, stop - start)[:] = _f64s(sbuf + 8 * start, stop - start)


@cfunc(types.void(types.voidptr, types.voidptr, types.voidptr, types.int32), **_JIT)
def reset(m, plugin_state, plugin_data, instance):
    """mjpPlugin.reset (mj_resetData): forget the snapshot."""
    h = carray(plugin_data, I.H_SIZE, np.int64)
    h[I.H_SNAP] = 0
    h[I.H_REDO] = 0
    h[I.H_FAILED] = 0


@cfunc(types.void(types.voidptr, types.int32), **_JIT)
def destroy(d, instance):
    """mjpPlugin.destroy: free the instance buffer with mju_free (no Python involved)."""
    plugin_data = _i64(capi.address_of(d) + _i64(_offset_address()))
    slot = carray(capi.voidptr(plugin_data + 8 * instance), 1, np.int64)
    buf = slot[0]
    if buf != 0:
        h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
        slot[0] = 0
        capi.call_one(h[_F_FREE], capi.voidptr(buf))


@cfunc(types.int32(types.voidptr, types.int32), **_JIT)
def nstate(m, instance):
    """mjpPlugin.nstate: the fluid has no state of its own (it is a function of q and q')."""
    return 0
