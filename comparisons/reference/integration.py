"""Integration of the reference's equations (DOP853), across input switches, up to contact."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.integrate import solve_ivp

from comparisons.inputs import Input, Switched
from comparisons.reference.equations import Equations, check_overlap, initial_state
from comparisons.reference.system import ReferenceSolution, ReferenceSystem, finite

_MAX_RTOL = 1e-10


def _switch_times(inp: Input | None) -> list[float]:
    if isinstance(inp, Switched):
        return [float(inp.t_switch), *_switch_times(inp.first), *_switch_times(inp.second)]
    return []


def _left_limit(inp: Input, t: float, attr: str) -> float:
    """``value``/``rate`` of ``inp`` as t is approached from below (``Switched`` aware)."""
    if isinstance(inp, Switched):
        return _left_limit(inp.first if t <= inp.t_switch else inp.second, t, attr)
    return float(getattr(inp, attr)(t))


def _apply_switch(model: Equations, t: float, y: np.ndarray) -> np.ndarray:
    """Carry the state across ``t`` where a commanded rate may jump.

    The forces ``dL/dq`` stay bounded while ``s''`` has a delta, so the generalized momenta of
    the free coordinates ``dL/dq' = M q' + offset(s')`` are continuous: solve for the new ``q'``.
    A jump of a commanded *position* would need an infinite rate and is rejected.
    """
    left_rates = [0.0, 0.0]
    right_rates = [0.0, 0.0]
    for i, inp in enumerate(model.inputs):
        if inp is None:
            continue
        left_v, right_v = _left_limit(inp, t, "value"), float(inp.value(t))
        if abs(left_v - right_v) > 1e-12 * max(1.0, abs(left_v)):
            raise ValueError(
                f"spheres[{i}].mass.input jumps in position at t = {t!r} "
                f"({left_v!r} -> {right_v!r}); use a position-continuous switch "
                "(inputs.continuous_switch)"
            )
        left_rates[i] = _left_limit(inp, t, "rate")
        right_rates[i] = float(inp.rate(t))
    if left_rates == right_rates:
        return y
    nq = model.nq
    mass = model.mass_matrix(t, y)
    momentum_gen = mass @ y[nq:] + model.offset(t, y, left_rates)
    out = y.copy()
    out[nq:] = np.linalg.solve(mass, momentum_gen - model.offset(t, y, right_rates))
    return out


# --------------------------------------------------------------------------------------------
# Integration
# --------------------------------------------------------------------------------------------


def integrate(
    system: ReferenceSystem,
    t_eval,
    state0: np.ndarray | None = None,
    p0=None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> ReferenceSolution:
    """Integrate the Euler-Lagrange equations of ``L = T_fluid + T_mu - V`` with DOP853.

    ``t_eval``: strictly increasing sample times; the run starts at ``t_eval[0]`` from
    ``state0`` (layout in the package docstring) or, when it is ``None``, from
    :func:`initial_state` at ``p0``. ``rtol`` may not exceed 1e-10. Integration stops at
    contact (``d = R1 + R2``, a terminal event) and returns only the samples before it.
    Switch times of :class:`~comparisons.inputs.Switched` inputs are integration breakpoints
    across which the free generalized momenta are conserved.
    """
    rtol = finite(rtol, "rtol")
    atol = finite(atol, "atol")
    if not 0.0 < rtol <= _MAX_RTOL:
        raise ValueError(f"rtol must be in (0, {_MAX_RTOL}] for the reference, got {rtol!r}")
    if not atol > 0.0:
        raise ValueError(f"atol must be positive, got {atol!r}")
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2:
        raise ValueError(f"t_eval must be a 1-D array of at least 2 times, got {t_eval.shape}")
    if not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval must be finite")
    if not np.all(np.diff(t_eval) > 0.0):
        raise ValueError("t_eval must be strictly increasing")
    model = Equations(system)
    t0, t_end = float(t_eval[0]), float(t_eval[-1])
    if state0 is None:
        y = initial_state(system, p0, t0)
    else:
        if p0 is not None:
            raise ValueError("pass either state0 or p0, not both")
        y = np.array(state0, dtype=float).ravel()
        if y.size != 2 * model.nq:
            raise ValueError(f"state0 must have {2 * model.nq} entries, got {y.size}")
        if not np.all(np.isfinite(y)):
            raise ValueError("state0 must be finite")
        check_overlap(model, y, "state0")

    breaks = sorted({b for inp in model.inputs for b in _switch_times(inp) if t0 < b <= t_end})
    bounds = [t0, *breaks]
    if bounds[-1] < t_end:
        bounds.append(t_end)
        ends_with_switch = False
    else:
        ends_with_switch = True

    def contact(t, yy):
        return model.separation(yy) - model.contact

    contact.terminal = True
    contact.direction = -1

    times: list[np.ndarray] = []
    states: list[np.ndarray] = []
    contact_time: float | None = None
    for seg, (a, b) in enumerate(itertools.pairwise(bounds)):
        last = seg == len(bounds) - 2
        if seg > 0:
            y = _apply_switch(model, a, y)
        if last and not ends_with_switch:
            mask = (t_eval >= a) & (t_eval <= b)
        else:
            mask = (t_eval >= a) & (t_eval < b)
        seg_t = t_eval[mask]
        extra_end = seg_t.size == 0 or seg_t[-1] != b  # need the end state to continue
        if extra_end:
            seg_t = np.append(seg_t, b)
        res = solve_ivp(
            model.rhs,
            (a, b),
            y,
            method="DOP853",
            t_eval=seg_t,
            rtol=rtol,
            atol=atol,
            events=contact,
        )
        if res.status == -1:
            raise RuntimeError(f"DOP853 failed on [{a}, {b}]: {res.message}")
        seg_y = res.y.T
        if res.status == 1:
            contact_time = float(res.t_events[0][0])
            times.append(res.t)
            states.append(seg_y)
            break
        y = seg_y[-1].copy()
        keep = res.t.size - 1 if extra_end else res.t.size
        times.append(res.t[:keep])
        states.append(seg_y[:keep])
    if contact_time is None and ends_with_switch:
        y = _apply_switch(model, t_end, y)
        times.append(np.array([t_end]))
        states.append(y[None, :])

    t_all = np.concatenate(times)
    y_all = np.concatenate(states, axis=0) if states else np.empty((0, 2 * model.nq))
    return _solution(model, t_all, y_all, contact_time)


def _solution(model: Equations, t: np.ndarray, y: np.ndarray, contact_time) -> ReferenceSolution:
    n = t.size
    dim, npos, nq = model.dim, model.npos, model.nq
    p = y[:, :npos].reshape(n, 2, dim)
    v = y[:, nq : nq + npos].reshape(n, 2, dim)
    s = np.zeros((n, 2))
    s_dot = np.zeros((n, 2))
    for i, inp in enumerate(model.inputs):
        if inp is not None:
            s[:, i] = [inp.value(float(tt)) for tt in t]
            s_dot[:, i] = [inp.rate(float(tt)) for tt in t]
    for j, i in enumerate(model.c.compliant):
        s[:, i] = y[:, npos + j]
        s_dot[:, i] = y[:, nq + npos + j]
    return ReferenceSolution(t=t, p=p, v=v, s=s, s_dot=s_dot, contact_time=contact_time)
