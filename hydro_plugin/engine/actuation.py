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
steps). Any other actuator, disabled actuator groups, actuator-level gravity compensation, joint
actuator-force limits or a control beyond ``mjMAXVAL`` (which MuJoCo zeroes with every other
control) make :func:`actuator_forces` call ``mj_fwdActuation`` as before.

Checks that the two agree: the first evaluation of each mjData computes both and keeps to
``mj_fwdActuation`` for good if they differ, and every step's ``advance``
(:mod:`hydro_plugin.engine.stepping`) compares the forces it used with those MuJoCo computed
(:func:`differs`); a difference switches that mjData to ``mj_fwdActuation`` and redoes the step.
"""

from __future__ import annotations

import mujoco

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel.jit import inline

_FIELD = {name: I.H_ACTUATION + k for k, name in enumerate(I.ACTUATION_FIELDS)}
TRNTYPE, DYNTYPE, GAINTYPE, BIASTYPE, TRNID, GAINPRM, BIASPRM, ACTNUM = (
    _FIELD[f"actuator_{name}"]
    for name in ("trntype", "dyntype", "gaintype", "biastype", "trnid", "gainprm", "biasprm",
                 "actnum")
)  # fmt: skip
CTRLLIMITED, FORCELIMITED, CTRLRANGE, FORCERANGE, DELAY, CTRLNUM, OUTNUM, CTRLADR, OUTADR = (
    _FIELD[f"actuator_{name}"]
    for name in ("ctrllimited", "forcelimited", "ctrlrange", "forcerange", "delay", "ctrlnum",
                 "outnum", "ctrladr", "outadr")
)  # fmt: skip
PLUGIN = _FIELD["actuator_plugin"]
JNT_ACTFRCLIMITED, JNT_ACTGRAVCOMP = _FIELD["jnt_actfrclimited"], _FIELD["jnt_actgravcomp"]
FLG_GRAVCOMP, DISABLEACTUATOR = _FIELD["flg_gravcomp"], _FIELD["opt.disableactuator"]
LENGTH, VELOCITY, MOMENT = (_FIELD[f"actuator_{n}"] for n in ("length", "velocity", "moment"))
MOMENT_ROWNNZ, MOMENT_ROWADR, MOMENT_COLIND = (
    _FIELD[f"moment_{n}"] for n in ("rownnz", "rowadr", "colind")
)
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
#: MuJoCo's bound on a sane control (mju_isBad): beyond it mj_fwdActuation zeroes every control.
MAXVAL = mujoco.mjMAXVAL
#: Relative difference beyond which the two computations differ, of the sum of the magnitudes of
#: the terms of each dof's force (gain u, bias terms, times the moments): they are the same sums,
#: so they agree to a few units of round-off, even where the terms cancel (a servo at its target).
AGREEMENT = 1e-12


@inline
def _covered(ma, h):
    """Whether every actuator of the model is of the kind :func:`direct_forces` computes, and
    nothing MuJoCo adds after the actuator forces applies (module docstring)."""
    nact, njnt = h[I.H_NACTUATOR], h[I.H_NJNT]
    disable = x.i32(ma + h[x.M_DISABLE])
    if disable & DSBL_ACTUATION or x.i32(ma + h[DISABLEACTUATOR]) != 0:
        return False
    actfrclimited = x.u8s(x.i64(ma + h[JNT_ACTFRCLIMITED]), njnt)
    actgravcomp = x.u8s(x.i64(ma + h[JNT_ACTGRAVCOMP]), njnt)
    gravcomp = x.u8s(ma + h[FLG_GRAVCOMP], 1)[0] != 0 and not disable & x.DSBL_GRAVITY
    for j in range(njnt):
        if actfrclimited[j] != 0 or (gravcomp and actgravcomp[j] != 0):
            return False
    trntype = x.i32s(x.i64(ma + h[TRNTYPE]), nact)
    dyntype = x.i32s(x.i64(ma + h[DYNTYPE]), nact)
    gaintype = x.i32s(x.i64(ma + h[GAINTYPE]), nact)
    biastype = x.i32s(x.i64(ma + h[BIASTYPE]), nact)
    trnid = x.i32s(x.i64(ma + h[TRNID]), 2 * nact)
    delay = x.f64s(x.i64(ma + h[DELAY]), nact)
    ctrlnum = x.i32s(x.i64(ma + h[CTRLNUM]), nact)
    outnum = x.i32s(x.i64(ma + h[OUTNUM]), nact)
    plugin = x.i32s(x.i64(ma + h[PLUGIN]), nact)
    actnum = x.i32s(x.i64(ma + h[ACTNUM]), nact)
    jnt_type = x.i32s(x.i64(ma + h[x.M_JNT_TYPE]), njnt)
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
        if actnum[i] != 0:  # an activation, which a force without dynamics would still use
            return False
    return True


@inline
def direct_forces(m, d, h, out, size):
    """out (nv) <- qfrc_actuator as mj_fwdActuation will compute it, for the actuators that
    :func:`_covered` accepts (module docstring), and size (nv) <- the sum of the magnitudes of
    its terms per dof (the scale of its round-off). Returns False, out undefined, for others,
    and where a control is beyond MAXVAL (MuJoCo then zeroes every control and warns)."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    if not _covered(ma, h):
        return False
    nact, nu = h[I.H_NACTUATOR], h[I.H_NU]
    ctrl = x.f64s(x.i64(da + h[x.D_CTRL]), nu)
    gainprm = x.f64s(x.i64(ma + h[GAINPRM]), NGAIN * nact)
    biasprm = x.f64s(x.i64(ma + h[BIASPRM]), NBIAS * nact)
    biastype = x.i32s(x.i64(ma + h[BIASTYPE]), nact)
    ctrllimited = x.u8s(x.i64(ma + h[CTRLLIMITED]), nu)  # per control, as MuJoCo clamps
    forcelimited = x.u8s(x.i64(ma + h[FORCELIMITED]), nact)
    ctrlrange = x.f64s(x.i64(ma + h[CTRLRANGE]), 2 * nu)
    forcerange = x.f64s(x.i64(ma + h[FORCERANGE]), 2 * nact)
    ctrladr = x.i32s(x.i64(ma + h[CTRLADR]), nact)
    outadr = x.i32s(x.i64(ma + h[OUTADR]), nact)
    # covered actuators have one output each: the output rows are the actuators
    length = x.f64s(x.i64(da + h[LENGTH]), nact)
    velocity = x.f64s(x.i64(da + h[VELOCITY]), nact)
    rownnz = x.i32s(x.i64(da + h[MOMENT_ROWNNZ]), nact)
    rowadr = x.i32s(x.i64(da + h[MOMENT_ROWADR]), nact)
    colind = x.i64(da + h[MOMENT_COLIND])
    moment = x.i64(da + h[MOMENT])
    clamp = not x.i32(ma + h[x.M_DISABLE]) & DSBL_CLAMPCTRL
    for a in range(out.shape[0]):
        out[a] = 0.0
        size[a] = 0.0
    for i in range(nact):
        c = ctrladr[i]
        u = ctrl[c]
        if clamp and ctrllimited[c] != 0:
            u = min(max(u, ctrlrange[2 * c]), ctrlrange[2 * c + 1])
        if not abs(u) <= MAXVAL:
            return False
        o = outadr[i]
        force = gainprm[NGAIN * i] * u
        terms = abs(force)
        if biastype[i] == BIAS_AFFINE:
            b = NBIAS * i
            b0, b1, b2 = biasprm[b], biasprm[b + 1] * length[o], biasprm[b + 2] * velocity[o]
            force += b0 + b1 + b2
            terms += abs(b0) + abs(b1) + abs(b2)
        if forcelimited[i] != 0:
            force = min(max(force, forcerange[2 * i]), forcerange[2 * i + 1])
        start = rowadr[o]
        for k in range(rownnz[o]):
            dof = x.i32(colind + 4 * (start + k))
            arm = x.f64(moment + 8 * (start + k))
            out[dof] += arm * force
            size[dof] += abs(arm) * terms
    return True


@inline
def differs(predicted, size, actual):
    """Whether the plugin's actuator forces and MuJoCo's differ beyond round-off: by more than
    AGREEMENT of the magnitude of the terms summed in some dof (`size`)."""
    for a in range(actual.shape[0]):
        if not abs(predicted[a] - actual[a]) <= AGREEMENT * size[a]:
            return True
    return False


@inline
def prediction(buf, h):
    """The instance's actuator forces as the plugin computed them (nv), and their scale (nv)."""
    nv = h[I.H_NV]
    both = x.section(buf, h, S_ACTF, 2 * nv)
    return both[:nv], both[nv:]


@inline
def actuator_forces(m, d, buf, h):
    """qfrc_actuator for the coupled solve: :func:`direct_forces` where it applies (and the
    mjData has not been switched to MuJoCo's), else mj_fwdActuation's. The first evaluation of
    each mjData computes both and compares them."""
    da = capi.address_of(d)
    nv = h[I.H_NV]
    predicted, size = prediction(buf, h)
    h[I.H_ACTDIRECT] = 0
    if h[I.H_ACTSLOW] == 0 and direct_forces(m, d, h, predicted, size):
        if h[I.H_ACTCHECKED] != 0:
            h[I.H_ACTDIRECT] = 1
            return predicted
        h[I.H_ACTCHECKED] = 1
        capi.call_generic(h[x.F_ACT], m, d)
        actual = x.f64s(x.i64(da + h[x.D_ACTUATOR]), nv)
        if differs(predicted, size, actual):
            h[I.H_ACTSLOW] = 1
        return actual
    capi.call_generic(h[x.F_ACT], m, d)
    return x.f64s(x.i64(da + h[x.D_ACTUATOR]), nv)
