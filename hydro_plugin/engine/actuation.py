"""The actuator forces that the coupled solve needs, computed before MuJoCo computes them.

The exact solve of :mod:`hydro_plugin.engine.compute` runs in the passive stage and needs
``qfrc_actuator``, which MuJoCo computes later (``mj_fwdActuation``). Calling
``mj_fwdActuation`` there costs as much as a fifth of the plugin's evaluation on the paper's
models, most of it MuJoCo's stage timer. For the common actuator, a slide or hinge joint driven
with a fixed gain and an affine bias or none (``motor``, ``position``, ``velocity``), without
activation, delay or plugin, the force is

    force_i = gain_i u_i + b_0 + b_1 l_i + b_2 l'_i   (u_i the control, clamped to ctrlrange),
    force_i clamped to forcerange,   qfrc_actuator = moment^T force,

from what MuJoCo has already computed at that point: the actuator lengths and moments (position
stage) and velocities (``mj_fwdVelocity``, before ``mj_passive``). :func:`direct_forces`
computes it, reading the model's parameters at every evaluation (a user may change a gain between
steps). Any other actuator, disabled actuator groups, actuator-level gravity compensation or joint
actuator-force limits make :func:`actuator_forces` call ``mj_fwdActuation`` as before.

Checks that the two agree: the first evaluation of each mjData computes both and keeps to
``mj_fwdActuation`` for good if they differ, and every step's ``advance``
(:mod:`hydro_plugin.engine.stepping`) compares the forces it used with those MuJoCo computed
(:func:`differs`); a difference switches that mjData to ``mj_fwdActuation`` and redoes the step.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I

(TRNTYPE, DYNTYPE, GAINTYPE, BIASTYPE, TRNID, GAINPRM, BIASPRM, CTRLLIMITED, FORCELIMITED,
 CTRLRANGE, FORCERANGE, DELAY, CTRLNUM, OUTNUM, CTRLADR, OUTADR, PLUGIN, JNT_ACTFRCLIMITED,
 JNT_ACTGRAVCOMP, FLG_GRAVCOMP, DISABLEACTUATOR, LENGTH, VELOCITY, MOMENT, MOMENT_ROWNNZ,
 MOMENT_ROWADR, MOMENT_COLIND) = range(I.H_ACTUATION, I.H_SECTION)  # fmt: skip
S_ACTF = I.S["actf"]
NGAIN, NBIAS = mujoco.mjNGAIN, mujoco.mjNBIAS
TRN_JOINT = int(mujoco.mjtTrn.mjTRN_JOINT)
TRN_JOINTINPARENT = int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)
JNT_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
JNT_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
DYN_NONE = int(mujoco.mjtDyn.mjDYN_NONE)
GAIN_FIXED = int(mujoco.mjtGain.mjGAIN_FIXED)
BIAS_NONE = int(mujoco.mjtBias.mjBIAS_NONE)
BIAS_AFFINE = int(mujoco.mjtBias.mjBIAS_AFFINE)
DSBL_ACTUATION = int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
DSBL_CLAMPCTRL = int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
#: Relative difference (of the largest |qfrc_actuator|) beyond which the two computations differ:
#: they are the same sums, so they agree to a few units of round-off.
AGREEMENT = 1e-12


@njit(**x.JIT)
def _ints(address, n):
    return carray(capi.voidptr(address), n, np.int32)


@njit(**x.JIT)
def _bytes(address, n):
    return carray(capi.voidptr(address), n, np.uint8)


@njit(**x.JIT)
def _covered(ma, h):
    """Whether every actuator of the model is of the kind :func:`direct_forces` computes, and
    nothing MuJoCo adds after the actuator forces applies (module docstring)."""
    nact, njnt = h[I.H_NACTUATOR], h[I.H_NJNT]
    disable = x.i32(ma + h[x.M_DISABLE])
    if disable & DSBL_ACTUATION or x.i32(ma + h[DISABLEACTUATOR]) != 0:
        return False
    actfrclimited = _bytes(x.i64(ma + h[JNT_ACTFRCLIMITED]), njnt)
    actgravcomp = _bytes(x.i64(ma + h[JNT_ACTGRAVCOMP]), njnt)
    gravcomp = _bytes(ma + h[FLG_GRAVCOMP], 1)[0] != 0 and not disable & x.DSBL_GRAVITY
    for j in range(njnt):
        if actfrclimited[j] != 0 or (gravcomp and actgravcomp[j] != 0):
            return False
    trntype = _ints(x.i64(ma + h[TRNTYPE]), nact)
    dyntype = _ints(x.i64(ma + h[DYNTYPE]), nact)
    gaintype = _ints(x.i64(ma + h[GAINTYPE]), nact)
    biastype = _ints(x.i64(ma + h[BIASTYPE]), nact)
    trnid = _ints(x.i64(ma + h[TRNID]), 2 * nact)
    delay = x.f64s(x.i64(ma + h[DELAY]), nact)
    ctrlnum = _ints(x.i64(ma + h[CTRLNUM]), nact)
    outnum = _ints(x.i64(ma + h[OUTNUM]), nact)
    plugin = _ints(x.i64(ma + h[PLUGIN]), nact)
    jnt_type = _ints(x.i64(ma + h[x.M_JNT_TYPE]), njnt)
    for i in range(nact):
        trn = trntype[i]
        if not (trn == TRN_JOINT or trn == TRN_JOINTINPARENT):
            return False
        joint = jnt_type[trnid[2 * i]]
        if not (joint == JNT_SLIDE or joint == JNT_HINGE):
            return False
        if dyntype[i] != DYN_NONE or gaintype[i] != GAIN_FIXED:
            return False
        if not (biastype[i] == BIAS_NONE or biastype[i] == BIAS_AFFINE):
            return False
        if delay[i] != 0.0 or ctrlnum[i] != 1 or outnum[i] != 1 or plugin[i] >= 0:
            return False
    return True


@njit(**x.JIT)
def direct_forces(m, d, h, out):
    """out (nv) <- qfrc_actuator as mj_fwdActuation will compute it, for the actuators that
    :func:`_covered` accepts (module docstring). Returns False, out undefined, for others."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    if not _covered(ma, h):
        return False
    nact, nu = h[I.H_NACTUATOR], h[I.H_NU]
    ctrl = x.f64s(x.i64(da + h[x.D_CTRL]), nu)
    gainprm = x.f64s(x.i64(ma + h[GAINPRM]), NGAIN * nact)
    biasprm = x.f64s(x.i64(ma + h[BIASPRM]), NBIAS * nact)
    biastype = _ints(x.i64(ma + h[BIASTYPE]), nact)
    ctrllimited = _bytes(x.i64(ma + h[CTRLLIMITED]), nact)
    forcelimited = _bytes(x.i64(ma + h[FORCELIMITED]), nact)
    ctrlrange = x.f64s(x.i64(ma + h[CTRLRANGE]), 2 * nact)
    forcerange = x.f64s(x.i64(ma + h[FORCERANGE]), 2 * nact)
    ctrladr = _ints(x.i64(ma + h[CTRLADR]), nact)
    outadr = _ints(x.i64(ma + h[OUTADR]), nact)
    # covered actuators have one output each: the output rows are the actuators
    length = x.f64s(x.i64(da + h[LENGTH]), nact)
    velocity = x.f64s(x.i64(da + h[VELOCITY]), nact)
    rownnz = _ints(x.i64(da + h[MOMENT_ROWNNZ]), nact)
    rowadr = _ints(x.i64(da + h[MOMENT_ROWADR]), nact)
    colind = x.i64(da + h[MOMENT_COLIND])
    moment = x.i64(da + h[MOMENT])
    clamp = not x.i32(ma + h[x.M_DISABLE]) & DSBL_CLAMPCTRL
    out[:] = 0.0
    for i in range(nact):
        u = ctrl[ctrladr[i]]
        if clamp and ctrllimited[i] != 0:
            u = min(max(u, ctrlrange[2 * i]), ctrlrange[2 * i + 1])
        o = outadr[i]
        force = gainprm[NGAIN * i] * u
        if biastype[i] == BIAS_AFFINE:
            b = NBIAS * i
            force += biasprm[b] + biasprm[b + 1] * length[o] + biasprm[b + 2] * velocity[o]
        if forcelimited[i] != 0:
            force = min(max(force, forcerange[2 * i]), forcerange[2 * i + 1])
        start = rowadr[o]
        for k in range(rownnz[o]):
            dof = x.i32(colind + 4 * (start + k))
            out[dof] += x.f64(moment + 8 * (start + k)) * force
    return True


@njit(**x.JIT)
def differs(predicted, actual):
    """Whether the plugin's actuator forces and MuJoCo's differ beyond round-off."""
    scale = 0.0
    for a in range(actual.shape[0]):
        scale = max(scale, abs(actual[a]))
    for a in range(actual.shape[0]):
        if not abs(predicted[a] - actual[a]) <= AGREEMENT * scale:
            return True
    return False


@njit(**x.JIT)
def actuator_forces(m, d, buf, h):
    """qfrc_actuator for the coupled solve: :func:`direct_forces` where it applies (and the
    mjData has not been switched to MuJoCo's), else mj_fwdActuation's. The first evaluation of
    each mjData computes both and compares them."""
    da = capi.address_of(d)
    nv = h[I.H_NV]
    predicted = x.section(buf, h, S_ACTF, nv)
    h[I.H_ACTDIRECT] = 0
    if h[I.H_ACTSLOW] == 0 and direct_forces(m, d, h, predicted):
        if h[I.H_ACTCHECKED] != 0:
            h[I.H_ACTDIRECT] = 1
            return predicted
        h[I.H_ACTCHECKED] = 1
        capi.call_generic(h[x.F_ACT], m, d)
        actual = x.f64s(x.i64(da + h[x.D_ACTUATOR]), nv)
        if differs(predicted, actual):
            h[I.H_ACTSLOW] = 1
        return actual
    capi.call_generic(h[x.F_ACT], m, d)
    return x.f64s(x.i64(da + h[x.D_ACTUATOR]), nv)
