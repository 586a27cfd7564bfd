"""Equations of motion ``M(q) q_f'' = Q - h`` of ``L = T_bodies + T_fluid - V``, and invariants.

With ``J``, ``Jw`` the Jacobians of a body's centre of mass and angular velocity with respect to
the free rates and ``a_b``, ``alpha_b`` the accelerations at ``q_f'' = 0``
(:mod:`.kinematics`), the Euler-Lagrange equations of the free coordinates are (exact, holonomic,
rheonomic joints included in ``a_b`` and ``alpha_b``)::

    M = sum_b (m J^T J + Jw^T I Jw) + Js^T (A_0 + A) Js + diag(armature),
    h = sum_b (m J^T a_b + Jw^T (I alpha_b + omega x I omega)) + Js^T ((A_0 + A) a_s + w),
    Q = -k (q - q_spring) - c q' + sum_b m J^T g + actuator forces + user forces,

with ``Js``, ``a_s`` the sphere centres' Jacobian and bias acceleration and ``(A_0 + A) a + w``
the fluid's Euler-Lagrange force on the centres (:mod:`.fluid`, Eqs. 3, 9, 12).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from comparisons.mechanism.fluid import added_mass_matrix, fluid_terms
from comparisons.mechanism.kinematics import Frames, cross, frames
from comparisons.mechanism.tree import Mechanism

#: ``ctrl(t) -> (nu,)``, ``forces(t, q, qdot) -> (njnt,)`` generalized forces (full q order).
Control = Callable[[float], np.ndarray]
Forces = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def full_state(
    mech: Mechanism, t: float, qf: np.ndarray, qfd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full ``(q, q', q'')`` at `t`: free entries from `qf`, `qfd` (q'' zero), prescribed ones
    from their functions."""
    n = len(mech.joints)
    q, qd, qdd = np.zeros(n), np.zeros(n), np.zeros(n)
    free = list(mech.free)
    q[free], qd[free] = qf, qfd
    for j, fn in mech.prescribed.items():
        q[j], qd[j], qdd[j] = (float(x) for x in fn(t))
    return q, qd, qdd


def _sphere_kinematics(mech: Mechanism, fr: Frames):
    """Sphere centres, velocities, bias accelerations ``(n, 3)`` and Jacobian ``(3n, nf)``."""
    pts = [fr.point(s.body, s.centre) for s in mech.spheres]
    nf = len(mech.free)
    if not pts:
        empty = np.zeros((0, 3))
        return empty, empty, empty, np.zeros((0, nf))
    P, V, a, J = (np.array([p[k] for p in pts]) for k in range(4))
    return P, V, a, J.reshape(3 * len(pts), nf)


def _world_inertia(fr: Frames, b: int, inertia: np.ndarray) -> np.ndarray:
    return fr.R[b] @ inertia @ fr.R[b].T


def mass_and_bias(
    mech: Mechanism, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, Frames]:
    """``(M, h, frames)``: the free equations read ``M q_f'' = Q - h``."""
    fr = frames(mech, q, qd, qdd)
    free = list(mech.free)
    M = np.diag([mech.joints[j].armature for j in free])
    h = np.zeros(len(free))
    for b, body in enumerate(mech.bodies):
        _, _, a_com, J = fr.point(b, body.com)
        Iw = _world_inertia(fr, b, body.inertia)
        Jw, w = fr.Jw[b], fr.w[b]
        M += body.mass * (J.T @ J) + Jw.T @ Iw @ Jw
        h += body.mass * (J.T @ a_com) + Jw.T @ (Iw @ fr.alpha[b] + cross(w, Iw @ w))
    if mech.spheres:
        P, V, a_s, Js = _sphere_kinematics(mech, fr)
        radii = [s.R for s in mech.spheres]
        A, wv = fluid_terms(P, V, radii, mech.rho, mech.variant)
        M += Js.T @ A @ Js
        h += Js.T @ (A @ a_s.ravel() + wv)
    return M, h, fr


def generalized_forces(
    mech: Mechanism,
    t: float,
    q: np.ndarray,
    qd: np.ndarray,
    fr: Frames,
    ctrl: Control | None = None,
    forces: Forces | None = None,
) -> np.ndarray:
    """``Q`` of the free coordinates: springs, damping, gravity, actuators, user forces."""
    Q = np.zeros(len(q))
    for j, jt in enumerate(mech.joints):
        Q[j] = -jt.stiffness * (q[j] - jt.springref) - jt.damping * qd[j]
    if mech.actuators:
        u = np.zeros(len(mech.actuators)) if ctrl is None else np.asarray(ctrl(t), dtype=float)
        for act, c in zip(mech.actuators, u, strict=True):
            if act.ctrlrange is not None:
                c = min(max(c, act.ctrlrange[0]), act.ctrlrange[1])
            length, rate = act.gear * q[act.joint], act.gear * qd[act.joint]
            force = act.gain * c + act.bias[0] + act.bias[1] * length + act.bias[2] * rate
            if act.forcerange is not None:
                force = min(max(force, act.forcerange[0]), act.forcerange[1])
            Q[act.joint] += act.gear * force
    if forces is not None:
        Q += np.asarray(forces(t, q, qd), dtype=float)
    free = list(mech.free)
    Qf = Q[free]
    if np.any(mech.gravity):
        for b, body in enumerate(mech.bodies):
            Qf += body.weight * body.mass * (fr.point(b, body.com)[3].T @ mech.gravity)
    return Qf


def accelerations(
    mech: Mechanism,
    t: float,
    qf: np.ndarray,
    qfd: np.ndarray,
    ctrl: Control | None = None,
    forces: Forces | None = None,
) -> np.ndarray:
    """``q_f''`` at time `t` and free state ``(qf, qfd)``."""
    q, qd, qdd = full_state(mech, t, qf, qfd)
    M, h, fr = mass_and_bias(mech, q, qd, qdd)
    return np.linalg.solve(M, generalized_forces(mech, t, q, qd, fr, ctrl, forces) - h)


def _rows(fn: Callable[[Mechanism, np.ndarray, np.ndarray], object]):
    """Apply a per-state invariant to one state ``(njnt,)`` or to rows ``(n, njnt)``."""

    def wrapped(mech: Mechanism, q, qdot):
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        if q.ndim == 1:
            return fn(mech, q, qdot)
        return np.array([fn(mech, a, b) for a, b in zip(q, qdot, strict=True)])

    wrapped.__doc__ = fn.__doc__
    wrapped.__name__ = fn.__name__
    return wrapped


def _state(mech: Mechanism, q: np.ndarray, qdot: np.ndarray):
    fr = frames(mech, q, qdot, np.zeros_like(q))
    P, V, _, _ = _sphere_kinematics(mech, fr)
    A = added_mass_matrix(P, [s.R for s in mech.spheres], mech.rho, mech.variant)
    return fr, P, V, (A @ V.ravel()).reshape(-1, 3)


@_rows
def energy(mech: Mechanism, q: np.ndarray, qdot: np.ndarray) -> float:
    """``T_bodies + T_fluid + V`` (springs, gravity) at full coordinates and rates."""
    fr, P, V, impulse = _state(mech, q, qdot)
    E = 0.5 * float(np.sum(impulse * V))
    for b, body in enumerate(mech.bodies):
        x, v, _, _ = fr.point(b, body.com)
        w = fr.w[b]
        E += 0.5 * body.mass * float(v @ v)
        E += 0.5 * float(w @ _world_inertia(fr, b, body.inertia) @ w)
        E -= body.weight * body.mass * float(mech.gravity @ x)
    for j, jt in enumerate(mech.joints):
        E += 0.5 * jt.armature * qdot[j] ** 2 + 0.5 * jt.stiffness * (q[j] - jt.springref) ** 2
    return E


@_rows
def momentum(mech: Mechanism, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Linear momentum: ``sum_b m v_com`` plus the fluid impulse ``sum_i ((A_0 + A) V)_i``."""
    fr, _, _, impulse = _state(mech, q, qdot)
    p = impulse.sum(axis=0)
    for b, body in enumerate(mech.bodies):
        p = p + body.mass * fr.point(b, body.com)[1]
    return p


@_rows
def angular_momentum(mech: Mechanism, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """About the world origin: ``sum_b (x m v + I omega)`` plus ``sum_i P_i x ((A_0 + A) V)_i``."""
    fr, P, _, impulse = _state(mech, q, qdot)
    L = np.cross(P, impulse).sum(axis=0) if len(P) else np.zeros(3)
    for b, body in enumerate(mech.bodies):
        x, v, _, _ = fr.point(b, body.com)
        L = L + body.mass * np.cross(x, v) + _world_inertia(fr, b, body.inertia) @ fr.w[b]
    return L
