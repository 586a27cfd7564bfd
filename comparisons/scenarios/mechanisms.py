"""Scenarios (a), (c) and (e) of issue 10: a rigid rod, a hinge pendulum, a joint limit.

(a) ``rod``: spheres R = 2 and 1 (rho = 1, shell masses 1) on the x axis, both internal masses
driven (xi1 = 0.6 cos 2t, xi2 = 0.4 cos(2t - 2.9)), joined by a rigid rod (a fixed tendon
x2 - x1 held by a tendon equality). No external force acts, so the total linear momentum
(bodies plus fluid impulse, :func:`hydro_plugin.state.linear_momentum`) is conserved; its drift
is compared with that of the same pair without the rod under the same integrator (issue 10,
item 7). The rod's force is internal and, with the constraint solved under M + A_q, moves no
momentum (with MuJoCo's constraint solved under M alone it moved 0.40 in 20 s, issue 10).

(c) ``pendulum``: a fluid sphere on a spring-loaded hinge pendulum swings past a sphere free to
translate in the plane (:func:`comparisons.mechanism.examples.pendulum_and_sphere`, the model
the reference's tests use): MuJoCo's sphere centres against the independent reference
(:mod:`comparisons.mechanism`, DOP853 at rtol 1e-12) at RK4 steps h, h/2, h/4, whose error
ratios show RK4's order (16 per halving).

(e) ``limit``: the compliant internal mass xi2 of ``line_compliant`` is thrown (xi2' = 2) against
a narrowed range |xi2| <= 0.3 and strikes its stops repeatedly while xi1 is driven: momentum drift
against the same model without the limit, under RK4 and Euler. The stop is elastic
(``solreflimit = (-1e4, 0)``: MuJoCo's direct stiffness, no damping). The limited and the free
runs are different motions, so the comparison is between two integration errors of one size; the
stop's own fast motion (about 100 rad/s) has an RK4 truncation error, which the scenario shows
vanishing as h^4 in a run with xi1 at rest (where nothing else moves fast).

MuJoCo's constraint solver runs to ``opt.tolerance = SOLVER_TOLERANCE``: the plugin makes
MuJoCo's constraint problem have the coupled minimiser, but MuJoCo's solver stops once its
improvement is below ``tolerance`` (1e-8 by default), and the acceleration it then returns is off
the minimiser by a residual that the fluid inertia A_q turns into momentum drift (the limit
report shows the default tolerance's run).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from comparisons.inputs import Input, Sinusoid
from comparisons.mechanism import Mechanism, examples, simulate
from comparisons.mujoco_rollout import initial_state, rollout
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from hydro_plugin.state import generalized_inertia, set_zero_sphere_momenta
from mjcf import builder

SOLVER_TOLERANCE = 1e-14
TIMESTEP = 5e-4
SERVO_OMEGA = 500.0
#: Simulated time of the rod and limit runs at horizon 1; momentum is sampled every 0.01 s.
SECONDS = 20.0
SAMPLE_EVERY = 20
INTEGRATORS = ("rk4", "euler")
ROD_INPUTS: dict[str, Input] = {"xi1": Sinusoid(0.6, 2.0), "xi2": Sinusoid(0.4, 2.0, -2.9)}
#: The rod holds the centres' distance to this (MuJoCo's soft equality, impedance 0.9999).
ROD_HOLD = 1e-6
LIMIT_INPUTS: dict[str, Input] = {"xi1": Sinusoid(0.6, 2.0)}
LIMIT_RANGE, LIMIT_THROW, LIMIT_STIFFNESS = 0.3, 2.0, 1.0e4
#: Largest momentum drift with the limit over that without: the two are integration errors of
#: one size (a limit acting under MuJoCo's inertia alone would be orders of magnitude above).
LIMIT_DRIFT_BOUND = 10.0
#: Pendulum: spring, initial swing (angle, rate), steps h, h/2, h/4, sample spacing, tolerances.
PENDULUM_K, PENDULUM_START = 50.0, (0.0, 1.5)
PENDULUM_STEPS = (0.02, 0.01, 0.005)
PENDULUM_SECONDS, PENDULUM_DT = 4.0, 0.04
PENDULUM_TOLERANCE, ORDER_TOLERANCE = 1e-5, 0.3


@dataclass
class DriftRun:
    """A MuJoCo run's samples: time, total momentum along x, centre distance, a joint."""

    t: np.ndarray
    p: np.ndarray
    d: np.ndarray
    q: np.ndarray

    @property
    def drift(self) -> float:
        return float(np.abs(self.p - self.p[0]).max())


def _drift_run(model, inputs, seconds, start: Callable, joint: str, progress=None) -> DriftRun:
    """Run `model` from the project's initial state changed by ``start(model, data)``."""
    data = mujoco.MjData(model)
    initial_state(model, data, inputs)
    start(model, data)
    run = rollout(model, inputs, seconds, sample_every=SAMPLE_EVERY, stop_at_contact=False,
                  record_invariants=True, data=data, progress=progress)  # fmt: skip
    return DriftRun(run.t, run.momentum[:, 0], run.separation, run.joint(joint))


def _part(progress: Progress, lo: float, hi: float) -> Progress:
    return None if progress is None else (lambda f: progress(lo + (hi - lo) * f))


def _seconds(horizon: float) -> float:
    return max(SECONDS * horizon, 1.0)


def rod_spec(rod: bool, integrator: str) -> mujoco.MjSpec:
    """(a)'s pair (x1 = -4, x2 = 2), optionally with the rod (:func:`mjcf.builder.add_rod`:
    tendon ``rod`` = x2 - x1 held at its initial length by a stiff tendon equality)."""
    config = builder.line(R=(2.0, 1.0), m=(1.0, 1.0), x0=(-4.0, 2.0), integrator=integrator,
                          timestep=TIMESTEP, servo_omega=SERVO_OMEGA)  # fmt: skip
    spec = builder.build_spec(config)
    spec.option.tolerance = SOLVER_TOLERANCE
    if rod:
        builder.add_rod(spec, "x1", "x2")
    return spec


def rigid_start(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Both spheres at one velocity (the rod's), the total momentum along x zero: x1 and x2
    each translate everything they carry, so p_x = sum of rows x1, x2 of (M + A_q) q'."""
    inertia = generalized_inertia(model, data)
    spheres = [int(model.joint(j).dofadr[0]) for j in ("x1", "x2")]
    others = np.setdiff1d(np.arange(model.nv), spheres)
    rows = inertia[spheres].sum(axis=0)
    data.qvel[spheres] = -rows[others] @ data.qvel[others] / rows[spheres].sum()


def _drift_ratios(runs: dict, what: str, seconds: float, bound: float) -> dict[str, Metric]:
    """Per integrator: momentum drift with the constraint `what` over that without (<= bound).
    A constraint that acted under MuJoCo's inertia alone would change the momentum by a good
    part of its impulse, orders of magnitude above either run's integration error."""
    return {
        f"{what}_{i}": Metric(
            runs[i, True].drift / runs[i, False].drift, bound,
            f"momentum drift with the {what} / without ({i.upper()}, {seconds:g} s)",
            compared=len(runs[i, True].t) - 1,
        )
        for i in INTEGRATORS
    }  # fmt: skip


def rod_scenario(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """(a) Rigid rod between unequal spheres: momentum drift against the free pair."""
    seconds = _seconds(horizon)
    runs: dict[tuple[str, bool], DriftRun] = {}
    for k, (integrator, rod) in enumerate((i, r) for i in INTEGRATORS for r in (False, True)):
        model = rod_spec(rod, integrator).compile()
        start = rigid_start if rod else (lambda m, d: None)
        runs[integrator, rod] = _drift_run(model, ROD_INPUTS, seconds, start, "xi1",
                                           _part(progress, k / 4, (k + 1) / 4))  # fmt: skip
    stretch = max(float(np.abs(runs[i, True].d - runs[i, True].d[0]).max()) for i in INTEGRATORS)
    metrics = _drift_ratios(runs, "rod", seconds, 1.0)  # rigid: less motion, less drift
    metrics["rod_holds"] = Metric(stretch, ROD_HOLD, "max |d - d(0)| of the rod's runs")
    drifts = ", ".join(
        f"{i.upper()} {runs[i, True].drift:.1e} with the rod, {runs[i, False].drift:.1e} without"
        for i in INTEGRATORS
    )
    free_d = runs["rk4", False].d
    notes = [
        f"Spheres R = 2 and 1 (shells 1, rho = 1) at x = -4 and 2, xi1 = 0.6 cos 2t, xi2 = 0.4 "
        f"cos(2t - 2.9) (servos {SERVO_OMEGA:g} rad/s, h = {TIMESTEP:g}), {seconds:g} s from zero "
        f"total momentum (with the rod, both spheres start at the common velocity that gives "
        f"it). Momentum drift: {drifts}.",
        f"The rod holds the centres' distance to {stretch:.1e}; without it the pair's distance "
        f"ranges over {free_d.min():.3f} to {free_d.max():.3f}.",
    ]
    figure = _drift_figure(
        out / "rod.png", "Rigid rod between unequal spheres",
        {f"{i.upper()}, {'rod' if r else 'free pair'}": run for (i, r), run in runs.items()},
        "centre distance d", lambda run: run.d,
    )  # fmt: skip
    data = {
        "momentum_drift": {f"{i}_{'rod' if r else 'free'}": v.drift for (i, r), v in runs.items()},
        "rod_stretch": stretch,
        "free_distance": [float(free_d.min()), float(free_d.max())],
        "parameters": {"R": [2.0, 1.0], "shells": [1.0, 1.0], "x0": [-4.0, 2.0],
                       "inputs": {k: repr(v) for k, v in ROD_INPUTS.items()},
                       "timestep": TIMESTEP, "seconds": seconds},
    }  # fmt: skip
    return ScenarioResult("rod", "(a) Rigid rod between unequal spheres - momentum", metrics,
                          figure, data, notes)  # fmt: skip


def limit_spec(limited: bool, integrator: str, timestep: float = TIMESTEP) -> mujoco.MjSpec:
    """``line_compliant`` with xi2's range narrowed to |xi2| <= LIMIT_RANGE behind an elastic
    stop (MuJoCo's direct solref: stiffness LIMIT_STIFFNESS, no damping), or with xi2 unlimited."""
    config = builder.line_compliant(integrator=integrator, timestep=timestep,
                                    servo_omega=SERVO_OMEGA)  # fmt: skip
    spec = builder.build_spec(config)
    spec.option.tolerance = SOLVER_TOLERANCE
    joint = spec.joint("xi2")
    if limited:
        joint.range = [-LIMIT_RANGE, LIMIT_RANGE]
        joint.solref_limit = [-LIMIT_STIFFNESS, 0.0]
    else:
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    return spec


def throw(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """xi2' = LIMIT_THROW, the spheres' generalized momenta zero again (total momentum zero)."""
    data.qvel[model.joint("xi2").dofadr[0]] = LIMIT_THROW
    set_zero_sphere_momenta(model, data)


def _strikes(run: DriftRun) -> int:
    outside = np.abs(run.q) > LIMIT_RANGE
    return int(np.count_nonzero(outside[1:] & ~outside[:-1]))


def limit_scenario(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """(e) Compliant mass striking its joint limit: momentum drift against no limit."""
    seconds, short = _seconds(horizon), max(5.0 * horizon, 2.0)
    loose = limit_spec(True, "rk4")
    loose.option.tolerance = mujoco.MjOption().tolerance
    cases = {(i, lim): (limit_spec(lim, i), LIMIT_INPUTS, seconds)
             for i in INTEGRATORS for lim in (False, True)}  # fmt: skip
    cases["default tolerance"] = (loose, LIMIT_INPUTS, seconds)
    for h in (TIMESTEP, TIMESTEP / 2):  # xi1 at rest: the stop is the only fast motion
        cases["at rest", h] = (limit_spec(True, "rk4", h), {}, short)
    cases["at rest", "no limit"] = (limit_spec(False, "rk4"), {}, short)
    runs = {key: _drift_run(spec.compile(), inputs, t, throw, "xi2",
                            _part(progress, k / len(cases), (k + 1) / len(cases)))
            for k, (key, (spec, inputs, t)) in enumerate(cases.items())}  # fmt: skip
    # the limited and the free runs are different motions with integration errors of one size
    # (their ratio scatters about 1; the report has it), so the bound is LIMIT_DRIFT_BOUND
    metrics = _drift_ratios(runs, "limit", seconds, LIMIT_DRIFT_BOUND)
    rest = [runs["at rest", h].drift for h in (TIMESTEP, TIMESTEP / 2)]
    metrics["limit_order"] = Metric(
        abs(math.log2(rest[0] / rest[1]) - 4.0), ORDER_TOLERANCE,
        f"xi1 at rest: |log2(drift(h) / drift(h/2)) - 4| (RK4, {short:g} s)",
        compared=len(runs["at rest", TIMESTEP].t) - 1,
    )  # fmt: skip
    strikes = _strikes(runs["rk4", True])
    drifts = ", ".join(
        f"{i.upper()} {runs[i, True].drift:.1e} with the limit, {runs[i, False].drift:.1e} without"
        for i in INTEGRATORS
    )
    notes = [
        f"line_compliant (R = 2, mu = 5, k = 45), xi1 = 0.6 cos 2t (servo {SERVO_OMEGA:g} rad/s, "
        f"h = {TIMESTEP:g}), xi2 thrown at {LIMIT_THROW:g} against |xi2| <= {LIMIT_RANGE:g} "
        f"(elastic stop, stiffness {LIMIT_STIFFNESS:.0e}): {strikes} strikes in {seconds:g} s "
        f"(RK4). Momentum drift: {drifts}. The two runs are different motions, so their drifts "
        "are two integration errors of the same size: over short windows the ratio scatters "
        "about 1.",
        f"With xi1 held at 0 the stop is the only fast motion (about 100 rad/s): the limited RK4 "
        f"run drifts {rest[0]:.1e} at h = {TIMESTEP:g} and {rest[1]:.1e} at h/2 (ratio "
        f"{rest[0] / rest[1]:.1f}; RK4: 16), the unlimited one "
        f"{runs['at rest', 'no limit'].drift:.1e}: the stop's drift is RK4's truncation error, "
        "vanishing as h^4 (an error of the constrained dynamics would not shrink with h).",
        f"With MuJoCo's default solver tolerance ({mujoco.MjOption().tolerance:g}) the limited "
        f"RK4 run drifts {runs['default tolerance'].drift:.1e} (against "
        f"{runs['rk4', True].drift:.1e} at {SOLVER_TOLERANCE:g}, this job's)"
        + (": the same, so MuJoCo's solver tolerance does not limit this run."
           if f"{runs['default tolerance'].drift:.1e}" == f"{runs['rk4', True].drift:.1e}"
           else ": where they differ, MuJoCo's solver stopped short of the coupled minimiser "
           "while the stop held."),
    ]
    shown = {(i, lim): f"{i.upper()}, {'limit' if lim else 'no limit'}"
             for i in INTEGRATORS for lim in (False, True)}  # fmt: skip
    shown |= {"default tolerance": "RK4, limit, solver tolerance 1e-8",
              ("at rest", TIMESTEP): "RK4, limit, xi1 at rest"}  # fmt: skip
    figure = _drift_figure(out / "limit.png", "Compliant mass on its joint limit",
                           {label: runs[k] for k, label in shown.items()}, r"$\xi_2$",
                           lambda run: run.q, bounds=LIMIT_RANGE)  # fmt: skip
    data = {
        "momentum_drift": {f"{i}_{'limit' if lim else 'free'}": runs[i, lim].drift
                           for i in INTEGRATORS for lim in (False, True)},
        "default_tolerance": runs["default tolerance"].drift,
        "at_rest": {"h": rest[0], "h/2": rest[1], "free": runs["at rest", "no limit"].drift},
        "strikes": strikes,
        "parameters": {"range": LIMIT_RANGE, "throw": LIMIT_THROW, "stiffness": LIMIT_STIFFNESS,
                       "timestep": TIMESTEP, "seconds": seconds, "at_rest_seconds": short},
    }  # fmt: skip
    return ScenarioResult("limit", "(e) Compliant mass on its joint limit - momentum", metrics,
                          figure, data, notes)  # fmt: skip


def _drift_figure(path, title, runs: dict[str, DriftRun], what, value, bounds=None) -> Path:
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, (label, run) in enumerate(runs.items()):
        style = {"color": f"C{k}"} if k < 4 else {"color": ("k", "grey")[k % 2], "ls": ":"}
        left.semilogy(run.t, np.abs(run.p - run.p[0]) + 1e-18, lw=0.8, label=label, **style)
        if k < 4:
            right.plot(run.t, value(run), lw=0.7, label=label)
    if bounds is not None:
        for b in (-bounds, bounds):
            right.axhline(b, color="k", lw=0.6, ls="--")
    left.set_xlabel("t")
    left.set_ylabel(r"$|p_x(t) - p_x(0)|$")
    left.legend(fontsize=7)
    right.set_xlabel("t")
    right.set_ylabel(what)
    right.legend(fontsize=7)
    fig.suptitle(title)
    return save_figure(fig, path)


def pendulum_model(h: float) -> mujoco.MjModel:
    """:func:`~comparisons.mechanism.examples.pendulum_and_sphere` (spring k = PENDULUM_K),
    RK4 at step `h`."""
    model = examples.pendulum_and_sphere(k=PENDULUM_K)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = h
    return model


def pendulum_scenario(
    out: Path, progress: Progress = None, horizon: float = 1.0
) -> ScenarioResult:
    """(c) Sphere on a spring pendulum beside a free sphere: against the reference, RK4 order."""
    seconds = PENDULUM_DT * max(25, round(PENDULUM_SECONDS * horizon / PENDULUM_DT))
    t = np.arange(0.0, seconds + 1e-9, PENDULUM_DT)
    model = pendulum_model(PENDULUM_STEPS[0])
    q0 = [PENDULUM_START[0], *model.qpos0[1:3]]  # the ball where the model puts it
    qd0 = [PENDULUM_START[1], 0.0, 0.0]
    reference = simulate(Mechanism.from_model(model), q0, qd0, t, rtol=1e-12, atol=1e-14)
    runs, errors = {}, {}
    for k, h in enumerate(PENDULUM_STEPS):
        model = pendulum_model(h)
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = q0, qd0
        runs[h] = rollout(model, {}, seconds, data=data, sample_every=round(PENDULUM_DT / h),
                          progress=_part(progress, k / 3, (k + 1) / 3))  # fmt: skip
        errors[h] = np.abs(runs[h].centres - reference.centres).max(axis=(1, 2))
    worst = {h: float(e.max()) for h, e in errors.items()}
    steps = PENDULUM_STEPS
    ratios = [worst[a] / worst[b] for a, b in zip(steps[:-1], steps[1:], strict=True)]
    order = max(abs(math.log2(r) - 4.0) for r in ratios)
    gap = np.linalg.norm(reference.centres[:, 1] - reference.centres[:, 0], axis=1)
    moved = np.ptp(reference.centres[:, 1, :2], axis=0)
    h0 = PENDULUM_STEPS[0]
    metrics = {
        "pendulum_error": Metric(
            max(worst.values()), PENDULUM_TOLERANCE,
            f"max centre error vs reference (RK4, h = {h0:g}, {h0 / 2:g}, {h0 / 4:g})",
            compared=len(t) - 1,
        ),
        "pendulum_order": Metric(
            order, ORDER_TOLERANCE, "max |log2(error ratio per halving of h) - 4|",
            compared=len(t) - 1,
        ),
    }  # fmt: skip
    notes = [
        f"examples.pendulum_and_sphere (bob R = 1 at L = 3 on a hinge spring k = {PENDULUM_K:g},"
        f" ball R = 1, shell 2, free in the plane), swing from {PENDULUM_START[0]:g} at rate "
        f"{PENDULUM_START[1]:g}, {seconds:g} s: the ball moves over ranges of {moved[0]:.3f} in x "
        f"and {moved[1]:.3f} in y; the spheres come within {gap.min() - 2.0:.3f} of touching.",
        "Max centre error against the reference: "
        + ", ".join(f"{v:.2e} (h = {h:g})" for h, v in worst.items())
        + "; ratios per halving " + ", ".join(f"{r:.2f}" for r in ratios) + " (RK4: 16).",
    ]  # fmt: skip
    figure = _pendulum_figure(out, runs, reference, errors, worst)
    data = {
        "errors": {f"{h:g}": v for h, v in worst.items()},
        "ratios": ratios,
        "ball_moved": moved.tolist(),
        "closest_gap": float(gap.min() - 2.0),
        "t": t[:: round(0.5 / PENDULUM_DT)].tolist(),
    }
    return ScenarioResult("pendulum", "(c) Sphere on a spring pendulum beside a free sphere",
                          metrics, figure, data, notes)  # fmt: skip


def _pendulum_figure(out, runs, reference, errors, worst) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    run = runs[PENDULUM_STEPS[-1]]
    for i, (name, colour) in enumerate((("bob", "tab:blue"), ("ball", "tab:orange"))):
        axes[0].plot(*run.centres[:, i, :2].T, color=colour, lw=1.0, label=f"{name} MuJoCo")
        axes[0].plot(*reference.centres[:, i, :2].T, "--", color="k", lw=0.6,
                     label="reference" if i == 0 else None)  # fmt: skip
        axes[0].add_patch(plt.Circle(tuple(run.centres[0, i, :2]), 1.0, fill=False, color=colour,
                                     lw=0.5, ls=":"))  # fmt: skip
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set_xlabel("x")
    axes[0].set_ylabel("y")
    axes[0].legend(fontsize=7)
    for h, e in errors.items():
        axes[1].semilogy(runs[h].t, e + 1e-18, lw=0.8, label=f"h = {h:g}")
    axes[1].set_xlabel("t")
    axes[1].set_ylabel("max centre error vs reference")
    axes[1].legend(fontsize=7)
    h = np.array(list(worst))
    axes[2].loglog(h, list(worst.values()), "o-", label="MuJoCo RK4")
    axes[2].loglog(h, worst[h[0]] * (h / h[0]) ** 4, ":", color="grey", label=r"$h^4$")
    axes[2].axhline(PENDULUM_TOLERANCE, color="tab:red", ls="-.", lw=0.6, label="tolerance")
    axes[2].set_xlabel("h")
    axes[2].set_ylabel("max centre error")
    axes[2].legend(fontsize=7)
    fig.suptitle("Spring pendulum beside a free sphere (RK4 against the reference)")
    return save_figure(fig, out / "pendulum.png")
