"""The matrix W with which MuJoCo's integrator turns forces into the accelerations it integrates.

Every integrator ends a step by solving W q'' = qfrc_smooth + qfrc_constraint (mj_Euler,
mj_RungeKutta, mj_implicit in engine_forward.c); the fluid's coupled solve must use the same
matrix, or MuJoCo would not integrate the accelerations the solve found:

- RK4: W = M;
- Euler: W = M + h diag(B), B the joint damping it integrates implicitly: per dof the velocity
  derivative of its damping force -v (b + p_1 |v| + p_2 v^2 ...) at the present q', from
  dof_damping and dof_dampingpoly plus what the joint inherits from its actuator, as
  ``mj_EulerSkip`` forms it (``mjd_xPolyForce``; B = dof_damping for linear damping);
- implicitfast: W = M - h D, D = d(qfrc_passive + qfrc_actuator)/dq' (``mjd_smooth_vel``
  without the bias terms) on M's sparsity, taken from its lower triangle as MuJoCo's LDL does,
  and for each standalone free body MuJoCo's local 6x6 block with the gyroscopic derivative
  (``mjd_freeMhat``);
- implicit: W = M - h D with the bias (Coriolis) derivatives, on D's whole sparsity.

W is block diagonal over MuJoCo's kinematic trees when M and D are (no tendon or actuator couples
two trees): :func:`tree_matrix` forms one tree's block, for the sphere-space solve of
:mod:`hydro_plugin.engine.sphere_space`; :func:`integrator_matrix` forms the whole nv x nv W.

The fluid's own force is integrated explicitly by the implicit integrators (MuJoCo includes a
plugin's passive force in qfrc_passive but not in D), as for every other plugin.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel.jit import inline

NPOLY = mujoco.mjNPOLY

@inline
def live_qvel(d, h):
    """The mjData's q' (nv,)."""
    return x.f64s(x.i64(capi.address_of(d) + h[x.D_QVEL]), h[I.H_NV])


@inline
def euler_damping(m, qvel, buf, h, B):
    """B (nv,) <- Euler's implicitly integrated joint damping per dof (module docstring: the
    velocity derivative of the dof's linear and polynomial damping and its actuator's, at the
    velocities `qvel`, the step's own; zero where Euler's damping is disabled, or where no dof
    has positive damping, a polynomial term or an actuator, as MuJoCo then steps explicitly);
    returns whether Euler integrates damping implicitly."""
    ma = capi.address_of(m)
    nv = h[I.H_NV]
    B[:] = 0.0
    if (x.i32(ma + h[x.M_DISABLE]) & (x.DSBL_EULERDAMP | x.DSBL_DAMPER)) != 0:
        return False
    damping = x.f64s(x.i64(ma + h[x.M_DAMPING]), nv)
    dampingpoly = x.f64s(x.i64(ma + h[x.M_DAMPINGPOLY]), NPOLY * nv)
    dof_jnt = carray(capi.voidptr(x.i64(ma + h[x.M_DOF_JNTID])), nv, np.int32)
    jnt_actuator = x.i64(ma + h[x.M_JNT_ACTUATORID])
    poly = x.section(buf, h, x.S_POLY, NPOLY)
    implicit = False  # mj_EulerSkip's test: any positive damping, polynomial term or actuator
    for a in range(nv):
        b = damping[a]
        actuated = x.i32(jnt_actuator + 4 * dof_jnt[a]) != -1
        implicit |= b > 0.0 or actuated
        for k in range(NPOLY):
            poly[k] = dampingpoly[NPOLY * a + k]
            implicit |= poly[k] != 0.0
        if actuated and h[x.F_ACTDAMP] != 0:
            b += capi.call_actuator_damping(
                h[x.F_ACTDAMP], m, np.int32(x.OBJ_JOINT), dof_jnt[a],
                capi.voidptr(poly.ctypes.data),
            )  # fmt: skip
        speed, power = abs(qvel[a]), 1.0  # mjd_xPolyForce(b, poly, q'_a, NPOLY, odd)
        for k in range(NPOLY):
            power *= speed
            b += (k + 2) * poly[k] * power
        B[a] = b
    if not implicit:  # MuJoCo then integrates explicitly (negative damping alone, say)
        B[:] = 0.0
    return implicit


@njit(**x.JIT)
def implicit_derivatives(m, d, h, integrator):
    """qDeriv <- D for the implicit integrators (``mjd_smooth_vel``; once per evaluation)."""
    if integrator == x.IMPLICITFAST or integrator == x.IMPLICIT:
        fast = integrator == x.IMPLICITFAST
        capi.call_smooth_vel(h[x.F_SMOOTHVEL], m, d, np.int32(0 if fast else 1))


@njit(**x.JIT)
def _implicit_terms(m, d, buf, h, W, fast, a0, k, j0, nj):
    """W -= h D on the dofs [a0, a0 + k) of the joints [j0, j0 + nj) as mj_implicit forms it
    (see the module docstring); qDeriv must hold D (:func:`implicit_derivatives`)."""
    ma = capi.address_of(m)
    da = capi.address_of(d)
    nv = h[I.H_NV]
    step = x.f64(ma + h[x.M_TIMESTEP])
    d_rownnz = x.i32s(x.i64(ma + h[x.M_D_ROWNNZ]), nv)
    d_rowadr = x.i32s(x.i64(ma + h[x.M_D_ROWADR]), nv)
    d_colind = x.i64(ma + h[x.M_D_COLIND])
    qderiv = x.i64(da + h[x.D_QDERIV])
    if not fast:
        for i in range(a0, a0 + k):
            for kd in range(d_rownnz[i]):
                j = x.i32(d_colind + 4 * (d_rowadr[i] + kd))
                W[i - a0, j - a0] -= step * x.f64(qderiv + 8 * (d_rowadr[i] + kd))
        return
    m_rownnz = x.i32s(x.i64(ma + h[x.M_M_ROWNNZ]), nv)
    m_rowadr = x.i32s(x.i64(ma + h[x.M_M_ROWADR]), nv)
    m_colind = x.i64(ma + h[x.M_M_COLIND])
    for i in range(a0, a0 + k):
        for km in range(m_rownnz[i]):
            j = x.i32(m_colind + 4 * (m_rowadr[i] + km))
            if j > i:
                continue
            for kd in range(d_rownnz[i]):
                if x.i32(d_colind + 4 * (d_rowadr[i] + kd)) == j:
                    value = step * x.f64(qderiv + 8 * (d_rowadr[i] + kd))
                    W[i - a0, j - a0] -= value
                    if j != i:
                        W[j - a0, i - a0] -= value
                    break
    block = x.section(buf, h, x.S_WORK, 36)
    jnt_type = x.i32s(x.i64(ma + h[x.M_JNT_TYPE]), h[I.H_NJNT])
    dof = a0
    for jnt in range(j0, j0 + nj):
        if jnt_type[jnt] == x.JNT_FREE:
            if capi.call_free_mhat(
                h[x.F_FREEMHAT], m, d, np.int32(jnt), step, capi.voidptr(block.ctypes.data)
            ):
                for r in range(6):
                    for c in range(6):
                        W[dof - a0 + r, dof - a0 + c] = block[6 * r + c]
            dof += 6
        elif jnt_type[jnt] == x.JNT_BALL:
            dof += 3
        else:
            dof += 1


@njit(**x.JIT)
def integrator_matrix(m, d, buf, h, W, integrator, qvel, derive):
    """W <- the integrator's matrix (module docstring), Euler's damping at the velocities
    `qvel` (the mjData's, :func:`live_qvel`, but for a step's reconstruction), the implicit
    integrators' D computed now (`derive`) or as qDeriv holds it (after a step: MuJoCo's own,
    from the state the step started from); returns whether it is symmetric positive definite
    by construction (Cholesky) or needs LU."""
    capi.call_full_m(h[x.F_FULLM], m, d, capi.voidptr(W.ctypes.data))
    nv = h[I.H_NV]
    if integrator == x.EULER:
        B = x.section(buf, h, x.S_DAMP, nv)
        if euler_damping(m, qvel, buf, h, B):
            step = x.f64(capi.address_of(m) + h[x.M_TIMESTEP])
            for a in range(nv):
                W[a, a] += step * B[a]
        return True
    if integrator == x.IMPLICITFAST or integrator == x.IMPLICIT:
        if derive:
            implicit_derivatives(m, d, h, integrator)
        _implicit_terms(m, d, buf, h, W, integrator == x.IMPLICITFAST, 0, nv, 0, h[I.H_NJNT])
        return False
    return True


@njit(**x.JIT)
def tree_matrix(m, d, buf, h, W, integrator, a0, k, j0, nj, damped):
    """W (k, k) <- the block of the integrator's matrix on one kinematic tree's dofs
    [a0, a0 + k) and joints [j0, j0 + nj), from MuJoCo's sparse M (d.M, rows of its lower
    triangle). Before the first tree of an evaluation: the damping section holds
    :func:`euler_damping` (Euler, `damped` whether it is nonzero) and qDeriv
    :func:`implicit_derivatives` (implicit integrators)."""
    ma = capi.address_of(m)
    nv = h[I.H_NV]
    m_rownnz = x.i32s(x.i64(ma + h[x.M_M_ROWNNZ]), nv)
    m_rowadr = x.i32s(x.i64(ma + h[x.M_M_ROWADR]), nv)
    m_colind = x.i64(ma + h[x.M_M_COLIND])
    M = x.i64(capi.address_of(d) + h[x.D_M])
    W[:, :] = 0.0
    for i in range(a0, a0 + k):
        for km in range(m_rownnz[i]):
            j = x.i32(m_colind + 4 * (m_rowadr[i] + km))
            value = x.f64(M + 8 * (m_rowadr[i] + km))
            W[i - a0, j - a0] = value
            W[j - a0, i - a0] = value
    if integrator == x.EULER:
        if damped:
            step = x.f64(ma + h[x.M_TIMESTEP])
            B = x.section(buf, h, x.S_DAMP, nv)
            for i in range(k):
                W[i, i] += step * B[a0 + i]
        return True
    if integrator == x.IMPLICITFAST or integrator == x.IMPLICIT:
        _implicit_terms(m, d, buf, h, W, integrator == x.IMPLICITFAST, a0, k, j0, nj)
        return False
    return True
