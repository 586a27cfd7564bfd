"""Exact forward kinematics of the tree: poses, velocities, Jacobians, bias accelerations.

MuJoCo's order is reproduced: a body's frame is its parent's, moved by ``body_pos``/``body_quat``,
then by each of its joints in order, each in the frame the joints before it left. A slide moves
the frame by ``axis (q - ref)``; a hinge turns it by ``q - ref`` about ``axis`` through ``pos``
(``T = Trans(pos) Rot(axis, q - ref) Trans(-pos)``).

Alongside the poses, one pass propagates (Newton's rigid-body kinematics, exact)::

    omega, v        angular velocity, origin velocity,
    Jw, Jv          their Jacobians with respect to the free joint rates,
    alpha_b, a_b    the accelerations at zero free joint accelerations (prescribed q'' included),

so that a point fixed in a body has acceleration ``J q_f'' + a_b`` exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from comparisons.mechanism.tree import Mechanism


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the unit quaternion ``(w, x, y, z)`` (MuJoCo's convention)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``u x w`` of two 3-vectors (np.cross is slow on 3-vectors)."""
    a0, a1, a2 = u
    b0, b1, b2 = w
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def skew(u: np.ndarray) -> np.ndarray:
    """``[u]x``: ``skew(u) @ w == cross(u, w)``."""
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = skew(axis)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


@dataclass
class Frames:
    """Per body (``Mechanism.bodies`` order): pose, velocity, Jacobians, bias accelerations."""

    R: np.ndarray  # (nb, 3, 3)
    o: np.ndarray  # (nb, 3) origin
    w: np.ndarray  # (nb, 3) angular velocity
    v: np.ndarray  # (nb, 3) origin velocity
    alpha: np.ndarray  # (nb, 3) angular acceleration at q_f'' = 0
    a: np.ndarray  # (nb, 3) origin acceleration at q_f'' = 0
    Jw: np.ndarray  # (nb, 3, nf)
    Jv: np.ndarray  # (nb, 3, nf)

    def point(self, b: int, local: np.ndarray):
        """``(x, v, a_b, J)`` of the point at `local` in body `b` (world frame)."""
        rw = self.R[b] @ local
        w = self.w[b]
        x = self.o[b] + rw
        v = self.v[b] + cross(w, rw)
        a = self.a[b] + cross(self.alpha[b], rw) + cross(w, cross(w, rw))
        J = self.Jv[b] - skew(rw) @ self.Jw[b]
        return x, v, a, J


def frames(mech: Mechanism, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> Frames:
    """Kinematics at full coordinates `q`, rates `qd` and accelerations `qdd` (joint order).

    Only the prescribed entries of `qdd` are used (the free ones are taken as zero).
    """
    nb = len(mech.bodies)
    col = {j: k for k, j in enumerate(mech.free)}
    nf = len(col)
    out = Frames(
        R=np.zeros((nb, 3, 3)), o=np.zeros((nb, 3)), w=np.zeros((nb, 3)), v=np.zeros((nb, 3)),
        alpha=np.zeros((nb, 3)), a=np.zeros((nb, 3)), Jw=np.zeros((nb, 3, nf)),
        Jv=np.zeros((nb, 3, nf)),
    )  # fmt: skip
    for b, body in enumerate(mech.bodies):
        if body.parent < 0:
            R, o = np.eye(3), np.zeros(3)
            w, v, al, a = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
            Jw, Jv = np.zeros((3, nf)), np.zeros((3, nf))
        else:
            p = body.parent
            R, o, w, v = out.R[p], out.o[p], out.w[p], out.v[p]
            al, a, Jw, Jv = out.alpha[p], out.a[p], out.Jw[p], out.Jv[p]
        # fixed placement in the parent
        r = R @ body.pos
        o = o + r
        v = v + cross(w, r)
        a = a + cross(al, r) + cross(w, cross(w, r))
        Jv = Jv - skew(r) @ Jw
        R = R @ body.rot
        for j in body.joints:
            jt = mech.joints[j]
            s, sd = q[j] - jt.ref, qd[j]
            sdd = qdd[j] if j in mech.prescribed else 0.0
            axis = R @ jt.axis
            if jt.kind == "slide":
                r = axis * s
                a = a + cross(al, r) + cross(w, cross(w, r))
                a = a + 2.0 * sd * cross(w, axis) + sdd * axis
                v = v + cross(w, r) + sd * axis
                Jv = Jv - skew(r) @ Jw
                if j in col:
                    Jv = Jv.copy()
                    Jv[:, col[j]] += axis
                o = o + r
            else:  # hinge: the anchor is fixed in both frames
                r1 = R @ jt.pos
                anchor = o + r1
                v_anchor = v + cross(w, r1)
                a_anchor = a + cross(al, r1) + cross(w, cross(w, r1))
                Jv_anchor = Jv - skew(r1) @ Jw
                al = al + sd * cross(w, axis) + sdd * axis
                w = w + sd * axis
                if j in col:
                    Jw = Jw.copy()
                    Jw[:, col[j]] += axis
                R = R @ axis_angle(jt.axis, s)
                r2 = -(R @ jt.pos)
                o = anchor + r2
                v = v_anchor + cross(w, r2)
                a = a_anchor + cross(al, r2) + cross(w, cross(w, r2))
                Jv = Jv_anchor - skew(r2) @ Jw
        out.R[b], out.o[b], out.w[b], out.v[b] = R, o, w, v
        out.alpha[b], out.a[b], out.Jw[b], out.Jv[b] = al, a, Jw, Jv
    return out


def centres(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """Sphere centres ``(n_spheres, 3)`` at full coordinates `q`."""
    zero = np.zeros(len(mech.joints))
    fr = frames(mech, np.asarray(q, dtype=float), zero, zero)
    return np.array([fr.R[s.body] @ s.centre + fr.o[s.body] for s in mech.spheres])


def check_overlap(mech: Mechanism, q: np.ndarray, what: str) -> None:
    """Raise ValueError naming the bodies of any two spheres that overlap at `q`."""
    P = centres(mech, q) if mech.spheres else np.zeros((0, 3))
    for i, si in enumerate(mech.spheres):
        for j in range(i + 1, len(mech.spheres)):
            sj = mech.spheres[j]
            d = float(np.linalg.norm(P[j] - P[i]))
            if d < si.R + sj.R:
                raise ValueError(
                    f"{what}: fluid spheres '{si.name}' and '{sj.name}' overlap (centre distance "
                    f"{d:.9g} < R1 + R2 = {si.R + sj.R:.9g})"
                )
