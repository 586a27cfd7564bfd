"""The step check of the engine plugin: ``advance`` (mjpPlugin.advance, end of each step).

``compute`` keeps a snapshot of the inputs it used (ctrl, qfrc_applied, xfrc_applied) and of the
state (:func:`save_state`). ``advance`` compares the inputs the step was integrated with against
that snapshot. They differ when the controls were set between the passive stage and actuation,
as with ``mj_step1``/``mj_step2`` (dm_control's legacy stepping): the step then restores the
snapshot state and redoes itself with ``mj_step``, so it is exact. An RK4 model stepped by
``mj_step2`` (which integrates with Euler) is redone the same way. So is a step whose actuator
forces, as MuJoCo computed them, differ from those the plugin computed itself for its solve
(:mod:`hydro_plugin.engine.actuation`; that mjData then takes MuJoCo's for good, and an RK4 step,
which cannot be redone, warns). A mismatch of inputs that cannot be redone raises
(:func:`hydro_plugin.engine.access.fail`). After a failed evaluation, and at once after a
failure of its own check, it sets the state to NaN, so a threaded ``mujoco.rollout`` ends that
trajectory (and not the next one it runs on the same mjData).
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, njit, types

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.engine.actuation import differs, prediction
from hydro_plugin.engine.integrator import integrator_matrix
from hydro_plugin.kernel import cholesky_solve, lu_solve
from hydro_plugin.kernel.jit import inline

G_ACTUATION_DIFFERS = I.G["actuation_differs"]
#: Fixed-point passes of :func:`_step_start` at most (each one solve with Euler's W).
RECONSTRUCTION_PASSES = 4
#: H_SNAP: no snapshot since the last step; a snapshot of the last evaluation; the snapshot of
#: an RK4 step's first evaluation, kept because its inputs were changed before the step's
#: later stages (:func:`keeps_step_start`), so the step is redone at its end.
SNAP_NONE, SNAP_TAKEN, SNAP_STALE_START = 0, 1, 2


@inline
def _state(m, d, buf, h, save):
    """Save (or restore) the snapshot state: qpos, qvel, act and time, or mjSTATE_FULLPHYSICS."""
    state = x.section(buf, h, x.S_SNAP_STATE, h[I.H_NSTATE])
    if h[I.H_FULLSNAP]:
        function = h[x.F_GETSTATE] if save else h[x.F_SETSTATE]
        capi.call_state(function, m, d, capi.voidptr(state.ctypes.data), np.int32(x.FULLPHYSICS))
        return
    da = capi.address_of(d)
    nq, nv, na = h[I.H_NQ], h[I.H_NV], h[I.H_NA]
    parts = (
        (x.f64s(x.i64(da + h[x.D_QPOS]), nq), 0),
        (x.f64s(x.i64(da + h[x.D_QVEL]), nv), nq),
        (x.f64s(x.i64(da + h[x.D_ACT]), na), nq + nv),
    )
    for live, start in parts:
        for k in range(live.shape[0]):
            if save:
                state[start + k] = live[k]
            else:
                live[k] = state[start + k]
    if not save:
        x.f64s(da + h[I.H_TIME], 1)[0] = x.section(buf, h, x.S_SNAP_TIME, 1)[0]


@inline
def _snapshot_parts(buf, h):
    """Views of the snapshot state's qpos, qvel and act (mjSTATE_FULLPHYSICS starts with the
    time; then qpos, qvel, act in either layout)."""
    nq, nv, na = h[I.H_NQ], h[I.H_NV], h[I.H_NA]
    state = x.section(buf, h, x.S_SNAP_STATE, h[I.H_NSTATE])
    o = 1 if h[I.H_FULLSNAP] else 0
    return state[o : o + nq], state[o + nq : o + nq + nv], state[o + nq + nv : o + nq + nv + na]


@njit(**x.JIT)
def _step_start(m, d, buf, h):
    """Recover the state an ``mj_step2`` step started from, out of the integrated one, and tell
    whether it differs from the snapshot (the state was written between the evaluation and the
    step, as in ``d.qvel[:] = v; mj_step2``). The step made q'+ = q' + h q'' with q'' solving
    W q'' = qfrc_smooth + qfrc_constraint (Euler's W for an RK4 model, which mj_step2 steps
    with Euler), then q+ = q (+) h q'+. Euler's W holds the damping's derivative at the start
    q' (polynomial damping makes it depend on q'), so q' is found by fixed-point iteration
    from the snapshot's: exact at once where the state was not written, or the damping is
    linear (the second pass then changes nothing). The implicit integrators' D is the qDeriv
    MuJoCo formed for the step, at its start (everything but qpos and qvel in the mjData is
    still of that state); the free bodies' blocks (mjd_freeMhat) are formed with the iterate in
    the mjData's q'."""
    da = capi.address_of(d)
    nq, nv = h[I.H_NQ], h[I.H_NV]
    M = x.block(buf, h, x.S_M, 0, nv, nv)
    qacc = x.section(buf, h, x.S_QACC, nv)
    integrator = x.i32(capi.address_of(m) + h[x.M_INTEGRATOR])
    smooth = x.f64s(x.i64(da + h[x.D_SMOOTH]), nv)
    constraint = x.f64s(x.i64(da + h[x.D_CONSTRAINT]), nv)
    piv = x.section(buf, h, x.S_PIV, nv)
    step = x.f64(capi.address_of(m) + h[x.M_TIMESTEP])
    qpos = x.f64s(x.i64(da + h[x.D_QPOS]), nq)
    qvel = x.f64s(x.i64(da + h[x.D_QVEL]), nv)
    start_qpos = x.section(buf, h, x.S_RECON_QPOS, nq)
    start_qvel = x.section(buf, h, x.S_RECON_QVEL, nv)
    start_qpos[:] = qpos
    capi.call_integrate_pos(
        h[x.F_INTEGRATE_POS], m, capi.voidptr(start_qpos.ctypes.data),
        capi.voidptr(qvel.ctypes.data), -step,
    )  # fmt: skip
    start_qvel[:] = _snapshot_parts(buf, h)[1]
    end_qvel = x.section(buf, h, x.S_RHS, nv)  # (free of the solves here)
    end_qvel[:] = qvel
    used = x.EULER if integrator == x.RK4 else integrator  # mj_step2 steps RK4 with Euler
    for _ in range(RECONSTRUCTION_PASSES):
        qvel[:] = start_qvel  # mjd_freeMhat (implicitfast) reads the mjData's q'
        symmetric = integrator_matrix(m, d, buf, h, M, used, start_qvel, False)
        qvel[:] = end_qvel
        for a in range(nv):
            qacc[a] = smooth[a] + constraint[a]
        if not (cholesky_solve(M, qacc) if symmetric else lu_solve(M, qacc, piv)):
            return False
        settled = True
        for a in range(nv):
            v = end_qvel[a] - step * qacc[a]
            settled &= v == start_qvel[a]
            start_qvel[a] = v
        if x.first_nonfinite(start_qvel) >= 0:
            return True  # written: MuJoCo's own guard sees it in the redone step
        if settled:
            break
    return not _is_snapshot_state(buf, h, start_qpos, start_qvel)


@inline
def _is_snapshot_state(buf, h, qpos, qvel):
    """Whether qpos and qvel are the snapshot's to 1e-9 (:func:`_all_close`)."""
    snap_qpos, snap_qvel, _ = _snapshot_parts(buf, h)
    return _all_close(qpos, snap_qpos) and _all_close(qvel, snap_qvel)


@inline
def save_state(m, d, buf, h):
    """The snapshot state of this evaluation (:func:`_state`)."""
    _state(m, d, buf, h, True)


@inline
def _differs(now, then):
    differs = False
    for k in range(now.shape[0]):  # branch-free: it vectorizes
        differs |= now[k] != then[k]
    return differs


@inline
def _inputs_changed(d, buf, h):
    """Whether ctrl, qfrc_applied or xfrc_applied differ from the last evaluation's snapshot."""
    da = capi.address_of(d)
    nu, nv, nbody = h[I.H_NU], h[I.H_NV], h[I.H_NBODY]
    return (
        _differs(x.f64s(x.i64(da + h[x.D_CTRL]), nu), x.section(buf, h, x.S_SNAP_CTRL, nu))
        or _differs(x.f64s(x.i64(da + h[x.D_APPLIED]), nv), x.section(buf, h, x.S_SNAP_APPLIED, nv))
        or _differs(
            x.f64s(x.i64(da + h[x.D_XFRC]), 6 * nbody),
            x.section(buf, h, x.S_SNAP_XFRC, 6 * nbody),
        )
    )


@inline
def keeps_step_start(m, d, buf, h):
    """Whether the evaluation now starting is a later stage of an RK4 step (``mj_RungeKutta``)
    whose first evaluation was made for other inputs: ctrl, qfrc_applied or xfrc_applied were
    changed after it, as when the stages are called one by one (``mj_fwdVelocity``, a new
    ``ctrl``, ``mj_fwdActuation``, ...) before ``mj_RungeKutta``. The first stage's
    acceleration is then not the fluid's, so that evaluation's snapshot is kept and ``advance``
    redoes the step from it (MuJoCo's RK4 forms its second stage at time + h/2 and its last at
    time + h; Euler's step has no later stage, and ``advance`` finds the inputs changed). Only
    a state that is the snapshot's second stage (:func:`_second_stage_of_snapshot`) counts: a
    state written after the first evaluation, or another simulation's set into this mjData,
    is integrated as before (not redone)."""
    if h[I.H_SNAP] == SNAP_NONE or h[I.H_REDO] != 0:
        return False
    ma = capi.address_of(m)
    if x.i32(ma + h[x.M_INTEGRATOR]) != x.RK4:
        return False
    step = x.f64(ma + h[x.M_TIMESTEP])
    start = x.section(buf, h, x.S_SNAP_TIME, 1)[0]
    late = x.f64(capi.address_of(d) + h[I.H_TIME]) - start
    if h[I.H_SNAP] == SNAP_STALE_START:  # its third and fourth stage (else: abandoned)
        return 0.25 * step < late < 1.25 * step
    return (
        abs(late - 0.5 * step) < 0.25 * step
        and _inputs_changed(d, buf, h)
        and _second_stage_of_snapshot(m, d, buf, h, 0.5 * step)
    )


@inline
def _second_stage_of_snapshot(m, d, buf, h, half):
    """Whether the mjData's qpos, qvel and act are RK4's second stage from the snapshot's (to
    1e-9), formed as mj_RungeKutta forms it: q = q_0 (+) (h/2) q'_0 (mj_integratePos, which
    normalizes quaternions, so a non-unit one written before the step matches),
    q' = q'_0 + (h/2) q''_0 and act = act_0 + (h/2) act_dot_0, q''_0 and act_dot_0 the first
    stage's, still in qacc and act_dot while the second stage's passive forces are formed."""
    da = capi.address_of(d)
    nq, nv, na = h[I.H_NQ], h[I.H_NV], h[I.H_NA]
    snap_qpos, snap_qvel, snap_act = _snapshot_parts(buf, h)
    stage_qpos = x.section(buf, h, x.S_RECON_QPOS, nq)
    stage_qpos[:] = snap_qpos
    capi.call_integrate_pos(
        h[x.F_INTEGRATE_POS], m, capi.voidptr(stage_qpos.ctypes.data),
        capi.voidptr(snap_qvel.ctypes.data), half,
    )  # fmt: skip
    if not _all_close(x.f64s(x.i64(da + h[x.D_QPOS]), nq), stage_qpos):
        return False
    qvel = x.f64s(x.i64(da + h[x.D_QVEL]), nv)
    qacc = x.f64s(x.i64(da + h[x.D_QACC]), nv)
    for a in range(nv):
        if not _close(qvel[a], snap_qvel[a] + half * qacc[a]):
            return False
    act = x.f64s(x.i64(da + h[x.D_ACT]), na)
    act_dot = x.f64s(x.i64(da + h[x.D_ACT_DOT]), na)
    for j in range(na):
        if not _close(act[j], snap_act[j] + half * act_dot[j]):
            return False
    return True


@inline
def _close(value, expected):
    """To 1e-9 (round-off of a reconstruction); a non-finite value is not close."""
    return abs(value - expected) <= 1e-9 * (1.0 + abs(expected))


@inline
def _all_close(values, expected):
    """:func:`_close` entry by entry."""
    for k in range(values.shape[0]):
        if not _close(values[k], expected[k]):
            return False
    return True


@inline
def _actuation_differs(d, buf, h):
    """Whether the actuator forces MuJoCo computed for this step differ from those the plugin
    computed itself for its solve (engine/actuation.py); if so, this mjData takes MuJoCo's from
    now on."""
    predicted, size = prediction(buf, h)
    actual = x.f64s(x.i64(capi.address_of(d) + h[x.D_ACTUATOR]), h[I.H_NV])
    if not differs(predicted, size, actual):
        return False
    h[I.H_ACTSLOW] = 1
    return True


@inline
def _end_failed(d, h):
    """The state of a simulation whose step failed where MuJoCo cannot be told (a worker thread
    of a threaded ``mujoco.rollout``, :func:`hydro_plugin.engine.access.fail`) becomes NaN."""
    if h[I.H_FAILED] != 0:
        da = capi.address_of(d)
        x.f64s(x.i64(da + h[x.D_QPOS]), h[I.H_NQ])[:] = np.nan
        x.f64s(x.i64(da + h[x.D_QVEL]), h[I.H_NV])[:] = np.nan
        h[I.H_FAILED] = 0
        h[I.H_SNAP] = 0


@inline
def _fail(d, buf, h, row):
    """access.fail from advance, which is the step's end: the state goes NaN now, not at the
    next step's advance, which may be another trajectory's (a threaded rollout runs many on one
    thread's mjData)."""
    x.fail(d, buf, h, row)
    _end_failed(d, h)


@inline
def _redo(m, d, h):
    """The step again, by mj_step from the state now in the mjData (H_REDO marks it)."""
    h[I.H_REDO] = 1
    capi.call_generic(h[x.F_STEP], m, d)
    h[I.H_REDO] = 0


@cfunc(types.void(types.voidptr, types.voidptr, types.int32), **x.JIT)
def advance(m, d, instance):
    """mjpPlugin.advance (end of each step): redo the step if its inputs changed after compute."""
    buf = x.buffer(d, instance)
    h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
    if h[I.H_FAILED] != 0:  # compute failed in this step
        _end_failed(d, h)
        return
    if h[I.H_STATUS] >= 0:
        return
    if h[I.H_SNAP] == SNAP_STALE_START:  # redo from the step's start, with the inputs now
        h[I.H_SNAP] = SNAP_NONE
        _state(m, d, buf, h, False)
        _redo(m, d, h)
        return
    if h[I.H_SNAP] == SNAP_NONE:
        _fail(d, buf, h, x.generic(h, x.G_NO_PASSIVE))
        return
    ma = capi.address_of(m)
    da = capi.address_of(d)
    step = x.f64(ma + h[x.M_TIMESTEP])
    now = x.f64(da + h[I.H_TIME])
    at_start = x.section(buf, h, x.S_SNAP_TIME, 1)[0] < now - 0.5 * step
    rk4_by_euler = x.i32(ma + h[x.M_INTEGRATOR]) == x.RK4 and at_start
    changed = _inputs_changed(d, buf, h)
    h[I.H_SNAP] = SNAP_NONE
    differed = not changed and h[I.H_ACTDIRECT] != 0 and _actuation_differs(d, buf, h)
    if not (changed or rk4_by_euler or differed):
        return
    if h[I.H_REDO] != 0 or not at_start:
        if differed and not rk4_by_euler:  # an RK4 step: integrated from stages, not redone
            x.warn(buf, h, x.generic(h, G_ACTUATION_DIFFERS))
            return
        _fail(d, buf, h, x.generic(h, x.G_INPUTS_CHANGED))
        return
    # the step was integrated with a force computed for other inputs: redo it exactly, from the
    # state it started from (the snapshot, unless the state was written after the evaluation)
    written = _step_start(m, d, buf, h)
    _state(m, d, buf, h, False)
    if written:
        nq, nv = h[I.H_NQ], h[I.H_NV]
        x.f64s(x.i64(da + h[x.D_QPOS]), nq)[:] = x.section(buf, h, x.S_RECON_QPOS, nq)
        x.f64s(x.i64(da + h[x.D_QVEL]), nv)[:] = x.section(buf, h, x.S_RECON_QVEL, nv)
    _redo(m, d, h)



@njit(**x.JIT)
def compiled_layout_key():
    """access.LAYOUT_KEY as it was when this module's compiled code was made."""
    return x.LAYOUT_KEY
