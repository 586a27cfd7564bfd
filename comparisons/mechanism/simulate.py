"""Integration (DOP853) and the zero-impulse displacement of a stroke cycle."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from comparisons.mechanism.dynamics import (
    Control,
    Forces,
    accelerations,
    full_state,
    momentum,
)
from comparisons.mechanism.kinematics import centres, check_overlap
from comparisons.mechanism.tree import Mechanism


@dataclass(frozen=True)
class Trajectory:
    """Samples of a run: ``q``, ``qdot`` ``(n_t, njnt)`` in model joint order (prescribed joints
    included, from their functions) and sphere ``centres`` ``(n_t, n_spheres, 3)``."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    centres: np.ndarray
    joints: tuple[str, ...]
    spheres: tuple[str, ...]

    def joint(self, name: str) -> np.ndarray:
        """The samples of joint `name`."""
        if name not in self.joints:
            raise KeyError(f"no joint '{name}'; joints are {self.joints}")
        return self.q[:, self.joints.index(name)]


def _vector(value, n: int, what: str, names) -> np.ndarray:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must hold {n} finite numbers (free joints {names}): {value!r}")
    return arr


def simulate(
    mechanism: Mechanism,
    q0,
    qdot0,
    t_eval,
    ctrl: Control | None = None,
    forces: Forces | None = None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> Trajectory:
    """Integrate from ``(q0, qdot0)`` (free joints, ``mechanism.free_names`` order) at
    ``t_eval[0]``, sampling at `t_eval` (strictly increasing).

    `ctrl`: ``t -> ctrl (nu,)`` (zero when None, as in MuJoCo); `forces`: ``(t, q, qdot) ->``
    extra generalized forces on every joint (model order).
    """
    nf, names = len(mechanism.free), mechanism.free_names
    y0 = np.concatenate([_vector(q0, nf, "q0", names), _vector(qdot0, nf, "qdot0", names)])
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2 or not np.all(np.diff(t_eval) > 0):
        raise ValueError("t_eval must be a strictly increasing 1-D array of at least 2 times")
    t0 = float(t_eval[0])
    check_overlap(mechanism, full_state(mechanism, t0, y0[:nf], y0[nf:])[0], f"state at t = {t0}")

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[nf:], accelerations(mechanism, t, y[:nf], y[nf:], ctrl, forces)])

    res = solve_ivp(
        rhs, (t0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol
    )
    if res.status != 0:
        raise RuntimeError(f"DOP853 failed: {res.message}")
    rows = [full_state(mechanism, t, y[:nf], y[nf:]) for t, y in zip(res.t, res.y.T, strict=True)]
    q = np.array([r[0] for r in rows])
    qdot = np.array([r[1] for r in rows])
    return Trajectory(
        t=res.t,
        q=q,
        qdot=qdot,
        centres=np.array([centres(mechanism, qq) for qq in q]),
        joints=tuple(jt.name for jt in mechanism.joints),
        spheres=tuple(s.name for s in mechanism.spheres),
    )


def _single_free(mechanism: Mechanism) -> None:
    if len(mechanism.free) != 1:
        raise ValueError(
            f"the zero-impulse connection needs exactly one free joint, got {mechanism.free_names}"
        )


def zero_momentum_rate(
    mechanism: Mechanism, t: float, x: float, direction=(1.0, 0.0, 0.0)
) -> float:
    """The free coordinate's rate that makes the momentum along `direction` vanish at `t`
    (bodies plus fluid impulse; it is affine in that rate, so two evaluations solve it)."""
    _single_free(mechanism)
    e = np.asarray(direction, dtype=float)
    q0, qd0, _ = full_state(mechanism, t, np.array([x]), np.array([0.0]))
    q1, qd1, _ = full_state(mechanism, t, np.array([x]), np.array([1.0]))
    b = float(e @ momentum(mechanism, q0, qd0))
    a = float(e @ momentum(mechanism, q1, qd1)) - b
    if not abs(a) > 0:
        raise ValueError(f"joint '{mechanism.free_names[0]}' carries no momentum along {e}")
    return -b / a


def zero_impulse_displacement(
    mechanism: Mechanism,
    period: float = 2.0 * math.pi,
    t0: float = 0.0,
    x0: float = 0.0,
    direction=(1.0, 0.0, 0.0),
    *,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> float:
    """Net change of the one free coordinate over ``[t0, t0 + period]`` when the total momentum
    along `direction` stays zero (the geometric phase of the prescribed stroke)."""
    _single_free(mechanism)

    def rate(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([zero_momentum_rate(mechanism, t, float(y[0]), direction)])

    res = solve_ivp(rate, (t0, t0 + period), [x0], method="DOP853", rtol=rtol, atol=atol)
    if res.status != 0:
        raise RuntimeError(f"DOP853 failed: {res.message}")
    return float(res.y[0, -1] - x0)
