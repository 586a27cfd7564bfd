"""Choosing the averaged model of a configuration, its slow start, and integrating it.

Initial slow positions: ``initial="centres"`` (default) starts at the oscillation centres
implied by the reference's zero-momentum start (:func:`comparisons.reference.initial_state`):
``c_i(0) = p_i(0) - kin_i(0)`` for commanded masses, i.e. ``p_i(0) + a_i xi_i(0) u_i``, and
``c_i(0) = p_i(0)`` for a sphere whose compliant mass starts at rest at ``s = 0``; with a compliant
mass the commanded sphere's centre is ``p_c(0) + a_c (xi_c(0) - mean xi_c) u``. Then
``p_hat(0) = p(0)`` for commanded-only systems. ``initial="positions"``: ``c_i(0) = p_i(0)`` (the
paper's "8 units apart"). Slow velocities start at zero. ``tests/test_averaged_line.py`` measures
both against the reference; "centres" is the better.

Contact: the run stops when the approximated positions ``p_hat = c + kin`` touch
(``|p_hat_2 - p_hat_1| = R_1 + R_2``), the reference's criterion.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from comparisons.averaged.commanded import NearCommanded, PaperCommanded
from comparisons.averaged.compliant import Compliant
from comparisons.averaged.model import Model
from comparisons.averaged.rates import frequencies, switches
from comparisons.averaged.system import System, build_system
from comparisons.inputs import Input
from mjcf.builder import SystemConfig

INITIAL = ("centres", "positions")
TRANSVERSE = ("lagrangian", "paper")
SLOW_INERTIA = ("total", "sphere")
_STEPS_PER_PERIOD = 16  # integrator step limit, so contact of the oscillating p_hat is caught
_CENTRE_ITERATIONS = 4  # fixed-point iterations for near-field centres (offset ~ d^-4 small)


@dataclass
class AveragedSolution:
    """Samples of an averaged-model run.

    ``t``: the requested times before contact (s). ``p``: approximated sphere centres
    ``p_hat = slow + kinematic``, shape ``(n, 2, dim)`` (dim 1 on the line, 2 in the plane).
    ``slow``: the slow (averaged) positions, same shape. ``contact_time``: the time ``p_hat``
    touched (``d = R1 + R2``), or ``None``. ``model``: ``"line"``, ``"line_compliant"``,
    ``"perpendicular"`` or ``"planar"``. ``initial``: the slow start used.
    """

    t: np.ndarray
    p: np.ndarray
    slow: np.ndarray
    contact_time: float | None
    model: str
    initial: str

    @property
    def kinematic(self) -> np.ndarray:
        """The fast part ``p - slow``, shape ``(n, 2, dim)``."""
        return self.p - self.slow

    @property
    def separation(self) -> np.ndarray:
        """``|p_hat_2 - p_hat_1|`` at each sample, shape ``(n,)``."""
        return np.linalg.norm(self.p[:, 1, :] - self.p[:, 0, :], axis=-1)

    @property
    def slow_separation(self) -> np.ndarray:
        """``|c_2 - c_1|`` at each sample, shape ``(n,)``."""
        return np.linalg.norm(self.slow[:, 1, :] - self.slow[:, 0, :], axis=-1)


def _model(
    system: System,
    slow0: np.ndarray,
    window: float | None,
    transverse: str,
    slow_inertia: str,
    near_field: bool,
) -> Model:
    if all(s.input is not None for s in system.spheres):
        if near_field:
            return NearCommanded(system, window)
        return PaperCommanded(system, window, transverse, slow_inertia)
    return Compliant(system, window, slow0, near_field, slow_inertia)


def _check_options(initial: str, transverse: str, slow_inertia: str, near_field: bool) -> None:
    if initial not in INITIAL:
        raise ValueError(f"initial must be one of {INITIAL}, got {initial!r}")
    if transverse not in TRANSVERSE:
        raise ValueError(f"transverse must be one of {TRANSVERSE}, got {transverse!r}")
    if slow_inertia not in SLOW_INERTIA:
        raise ValueError(f"slow_inertia must be one of {SLOW_INERTIA}, got {slow_inertia!r}")
    if near_field and (transverse != "lagrangian" or slow_inertia != "total"):
        raise ValueError(
            "near_field=True derives the transverse force and the slow inertia from the "
            "Lagrangian; leave transverse='lagrangian' and slow_inertia='total'"
        )


def slow_forces(
    config: SystemConfig,
    inputs: Mapping[str, Input],
    slow_positions,
    t: float = 0.0,
    *,
    window: float | None = None,
    transverse: str = "lagrangian",
    near_field: bool = False,
) -> np.ndarray:
    """The averaged hydrodynamic forces on both spheres at slow positions ``c``, shape (2, dim).

    ``slow_positions``: shape ``(2, dim)`` (dim 1 for line configs); ``t`` selects the active
    input pieces (s). Units: mass x length / s^2. With a compliant mass the line of centres is
    that of ``slow_positions``.
    """
    _check_options("centres", transverse, "total", near_field)
    system = build_system(config, inputs)
    slow = np.asarray(slow_positions, dtype=float).reshape(2, system.dim)
    return _model(system, slow, window, transverse, "total", near_field).forces(float(t), slow)


# --------------------------------------------------------------------------------------------
# Integration
# --------------------------------------------------------------------------------------------


def averaged(
    config: SystemConfig,
    inputs: Mapping[str, Input],
    t_eval,
    initial: str = "centres",
    *,
    p0=None,
    window: float | None = None,
    transverse: str = "lagrangian",
    slow_inertia: str = "total",
    near_field: bool = False,
    rtol: float = 1e-9,
    atol: float = 1e-11,
) -> AveragedSolution:
    """Integrate the averaged model of ``config`` driven by ``inputs`` (package docstring).

    ``inputs`` maps the commanded joints ('xi1', 'eta1', ...) to inputs, as for
    :func:`comparisons.systems.reference_system`. The model is chosen from ``config``: both
    masses commanded on a line -> ``"line"`` (Eqs. 4, 6); one compliant mass moving along the
    line of centres -> ``"line_compliant"`` (Sec. II.C + Eq. 4); one compliant mass moving
    across it -> ``"perpendicular"`` (Sec. III.A, Eq. 10; slow motion along the fixed line of
    centres); both commanded in the plane -> ``"planar"`` (Eqs. 11, 13, 14; Sec. III.A with both
    masses commanded is its special case ``u_i`` perpendicular to ``e``).

    ``t_eval``: strictly increasing sample times (s); the run starts at ``t_eval[0]``.
    ``initial``: ``"centres"`` (default) or ``"positions"`` (package docstring). ``p0``: initial
    sphere centres ``(2, dim)``, default the config's. ``window``: averaging window (s) for
    commands that are not sinusoids. ``transverse``: ``"lagrangian"`` or ``"paper"`` (Eq. 14 as
    printed). ``slow_inertia``: ``"total"`` (``M_i + mu_i``) or ``"sphere"`` (``M_i``).
    ``near_field``: add the ``O(d^-7)`` terms the paper drops. Stops at contact of ``p_hat``.
    """
    _check_options(initial, transverse, slow_inertia, near_field)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2 or not np.all(np.diff(t_eval) > 0.0):
        raise ValueError("t_eval must be a strictly increasing 1-D array of at least 2 times")
    if not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval must be finite")
    system = build_system(config, inputs)
    dim = system.dim
    pos = system.p0 if p0 is None else np.asarray(p0, dtype=float).reshape(2, dim)
    if not np.linalg.norm(pos[1] - pos[0]) > system.contact:
        raise ValueError("spheres overlap or touch at the start")
    t0 = float(t_eval[0])
    model = _model(system, pos, window, transverse, slow_inertia, near_field)
    slow0 = pos.copy()
    if initial == "centres":
        for _ in range(_CENTRE_ITERATIONS):  # exact after one pass unless near_field
            slow0 = pos + model.centre_offset(t0, slow0)
    if not np.linalg.norm(slow0[1] - slow0[0]) > system.contact:
        raise ValueError("the slow start overlaps or touches")

    def rhs(t, y):
        slow = y[: 2 * dim].reshape(2, dim)
        vel = y[2 * dim :].reshape(2, dim)
        return np.concatenate([y[2 * dim :], model.accel(t, slow, vel).ravel()])

    def contact(t, y):
        slow = y[: 2 * dim].reshape(2, dim)
        p = slow + model.kinematic(t, slow)
        return float(np.linalg.norm(p[1] - p[0])) - system.contact

    contact.terminal = True
    contact.direction = -1

    sph = system.spheres
    freqs = [w for s in sph if s.input is not None for w in frequencies(s.input) if w > 0]
    periods = [2.0 * math.pi / w for w in freqs] + ([window] if window else [])
    max_step = min(periods) / _STEPS_PER_PERIOD if periods else np.inf
    y = np.concatenate([slow0.ravel(), np.zeros(2 * dim)])
    if contact(t0, y) <= 0.0:
        raise ValueError("the approximated positions overlap or touch at the start")
    # Integrate piecewise between input switches (the averaged force jumps there).
    t_end = float(t_eval[-1])
    breaks = sorted({b for s in sph if s.input is not None for b in switches(s.input)})
    bounds = [t0, *[b for b in breaks if t0 < b < t_end], t_end]
    times, states = [], []
    contact_time = None
    for a, b in itertools.pairwise(bounds):
        last = b == t_end
        seg_t = t_eval[(t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))]
        res = solve_ivp(
            rhs,
            (a, b),
            y,
            method="DOP853",
            t_eval=seg_t,
            events=contact,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            dense_output=not last,
        )
        if res.status == -1:
            raise RuntimeError(f"averaged model integration failed on [{a}, {b}]: {res.message}")
        times.append(res.t)
        states.append(res.y.T)
        if res.status == 1:
            contact_time = float(res.t_events[0][0])
            break
        if not last:
            y = res.sol(b)
    t_out = np.concatenate(times)
    y_out = np.concatenate(states, axis=0)
    if contact_time is not None:
        keep = t_out < contact_time
        t_out, y_out = t_out[keep], y_out[keep]
    slow = y_out[:, : 2 * dim].reshape(-1, 2, dim)
    kin = [model.kinematic(float(tt), sl) for tt, sl in zip(t_out, slow, strict=True)]
    p = slow + (np.array(kin) if kin else np.empty((0, 2, dim)))
    return AveragedSolution(
        t=t_out, p=p, slow=slow, contact_time=contact_time, model=model.name, initial=initial
    )
