"""The matrix W with which MuJoCo's integrator turns forces into the accelerations it integrates.

Every integrator ends a step by solving W q'' = qfrc_smooth + qfrc_constraint (mj_Euler,
mj_RungeKutta, mj_implicit in engine_forward.c); the fluid's coupled solve must use the same
matrix, or MuJoCo would not integrate the accelerations the solve found:

- RK4: W = M;
- Euler: W = M + h diag(B), B the joint damping it integrates implicitly (dof_damping and the
  damping a joint inherits from its actuator; polynomial damping is refused at init);
- implicitfast: W = M - h D, D = d(qfrc_passive + qfrc_actuator)/dq' (``mjd_smooth_vel``
  without the bias terms) on M's sparsity, taken from its lower triangle as MuJoCo's LDL does,
  and for each standalone free body MuJoCo's local 6x6 block with the gyroscopic derivative
  (``mjd_freeMhat``);
- implicit: W = M - h D with the bias (Coriolis) derivatives, on D's whole sparsity.

The fluid's own force is integrated explicitly by the implicit integrators (MuJoCo includes a
plugin's passive force in qfrc_passive but not in D), as for every other plugin.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I


@njit(**x.JIT)
def _euler_damping(m, buf, h, W):
    """W += h diag(B) (Euler's implicit joint damping); returns whether any B is nonzero."""
    ma = capi.address_of(m)
    nv = h[I.H_NV]
    damped = False
    if (x.i32(ma + h[x.M_DISABLE]) & (x.DSBL_EULERDAMP | x.DSBL_DAMPER)) != 0:
        return damped
    step = x.f64(ma + h[x.M_TIMESTEP])
    damping = x.f64s(x.i64(ma + h[x.M_DAMPING]), nv)
    dof_jnt = carray(capi.voidptr(x.i64(ma + h[x.M_DOF_JNTID])), nv, np.int32)
    jnt_actuator = x.i64(ma + h[x.M_JNT_ACTUATORID])
    poly = x.section(buf, h, x.S_POLY, 2)
    for a in range(nv):
        b = damping[a]
        if x.i32(jnt_actuator + 4 * dof_jnt[a]) != -1 and h[x.F_ACTDAMP] != 0:
            poly[:] = 0.0
            b += capi.call_actuator_damping(
                h[x.F_ACTDAMP], m, np.int32(x.OBJ_JOINT), dof_jnt[a],
                capi.voidptr(poly.ctypes.data),
            )  # fmt: skip
        if W.shape[0]:
            W[a, a] += step * b
        damped = damped or b != 0.0
    return damped


@njit(**x.JIT)
def solves_with_m(m, buf, h, integrator):
    """Whether the integrator's W is M itself (RK4; Euler without implicit damping), so that
    MuJoCo's sparse factor of M (``mj_solveM``) applies W^-1."""
    if integrator == x.RK4:
        return True
    if integrator != x.EULER:
        return False
    none = x.section(buf, h, x.S_WORK, 0).reshape((0, 0))
    return not _euler_damping(m, buf, h, none)


@njit(**x.JIT)
def _ints(address, n):
    return carray(capi.voidptr(address), n, np.int32)


@njit(**x.JIT)
def _implicit_terms(m, d, buf, h, W, fast):
    """W -= h D as mj_implicit forms it (see the module docstring)."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    nv = h[I.H_NV]
    step = x.f64(ma + h[x.M_TIMESTEP])
    capi.call_smooth_vel(h[x.F_SMOOTHVEL], m, d, np.int32(0 if fast else 1))
    d_rownnz = _ints(x.i64(ma + h[x.M_D_ROWNNZ]), nv)
    d_rowadr = _ints(x.i64(ma + h[x.M_D_ROWADR]), nv)
    d_colind = x.i64(ma + h[x.M_D_COLIND])
    qderiv = x.i64(da + h[x.D_QDERIV])
    if not fast:
        for i in range(nv):
            for k in range(d_rownnz[i]):
                j = x.i32(d_colind + 4 * (d_rowadr[i] + k))
                W[i, j] -= step * x.f64(qderiv + 8 * (d_rowadr[i] + k))
        return
    m_rownnz = _ints(x.i64(ma + h[x.M_M_ROWNNZ]), nv)
    m_rowadr = _ints(x.i64(ma + h[x.M_M_ROWADR]), nv)
    m_colind = x.i64(ma + h[x.M_M_COLIND])
    for i in range(nv):
        for k in range(m_rownnz[i]):
            j = x.i32(m_colind + 4 * (m_rowadr[i] + k))
            if j > i:
                continue
            for kd in range(d_rownnz[i]):
                if x.i32(d_colind + 4 * (d_rowadr[i] + kd)) == j:
                    value = step * x.f64(qderiv + 8 * (d_rowadr[i] + kd))
                    W[i, j] -= value
                    if j != i:
                        W[j, i] -= value
                    break
    block = x.section(buf, h, x.S_WORK, 36)
    jnt_type = _ints(x.i64(ma + h[x.M_JNT_TYPE]), h[I.H_NJNT])
    dof = 0
    for jnt in range(h[I.H_NJNT]):
        if jnt_type[jnt] == x.JNT_FREE:
            if capi.call_free_mhat(
                h[x.F_FREEMHAT], m, d, np.int32(jnt), step, capi.voidptr(block.ctypes.data)
            ):
                for r in range(6):
                    for c in range(6):
                        W[dof + r, dof + c] = block[6 * r + c]
            dof += 6
        elif jnt_type[jnt] == x.JNT_BALL:
            dof += 3
        else:
            dof += 1


@njit(**x.JIT)
def integrator_matrix(m, d, buf, h, W, integrator):
    """W <- the integrator's matrix (module docstring); returns whether it is symmetric
    positive definite by construction (Cholesky) or needs LU."""
    capi.call_full_m(h[x.F_FULLM], m, d, capi.voidptr(W.ctypes.data))
    if integrator == x.EULER:
        _euler_damping(m, buf, h, W)
        return True
    if integrator == x.IMPLICITFAST:
        _implicit_terms(m, d, buf, h, W, True)
        return False
    if integrator == x.IMPLICIT:
        _implicit_terms(m, d, buf, h, W, False)
        return False
    return True
