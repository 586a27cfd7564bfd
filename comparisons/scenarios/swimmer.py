"""Scenario (d) of issue 10: the collinear three-sphere swimmer's net displacement per stroke.

Three spheres (R = 1, rho = 1, shell masses 1, no internal masses; :mod:`mjcf.swimmer3`) on the
x axis, no external force. The middle sphere slides on ``x``; the stroke joints are driven
through their position servos (natural frequency omega, critically damped, velocity
feed-forward) along the prescribed stroke d12 = 3 + 0.5 cos t, d23 = 3 + 0.5 sin t, from zero
total linear momentum (bodies plus fluid impulse). With no external force that momentum stays
zero, so the swimmer's position is the zero-impulse (geometric-phase) integral of the stroke:
each cycle it advances by Delta = oint dx, dx = -(p_x along the stroke rates) / (p_x per unit
x'), integrated by the independent reference (:func:`comparisons.mechanism.
zero_impulse_displacement`, which reads only the geometry of the MJCF).

Measured: the displacement per stroke cycle of the swimmer's centre (the mean of the three
sphere centres, x + (d23 - d12)/3) between t = 2 pi k and 2 pi (k + 1); the middle sphere's
agrees from the second cycle on (its first cycle also holds the servo's start-up transient,
which changes d23 - d12 between t = 0 and 2 pi). The step is h = 2 pi / N so that cycle ends are
steps. The residual against the reference is the servo's tracking error, which scales as
omega^-2 and does not depend on h: the scenario shows both convergences, and runs at
omega = 500 rad/s (the shipped model's 100 rad/s, chosen for the dm_control task, gives 2.2e-4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from comparisons.inputs import Input, Sinusoid
from comparisons.mechanism import Mechanism, zero_impulse_displacement, zero_momentum_rate
from comparisons.mujoco_rollout import rollout
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from hydro_plugin.state import generalized_inertia
from mjcf import swimmer3

PERIOD = 2.0 * math.pi
#: Stroke cycles of the main run at horizon 1 (never fewer than 2).
CYCLES = 8
#: Steps per stroke cycle (h = 2 pi / 6000 = 1.05e-3, next to the shipped 1e-3) and samples
#: per cycle (a divisor of every N used).
STEPS_PER_CYCLE = 6000
SAMPLES_PER_CYCLE = 50
#: Servo frequency of the main run (rad/s). The shipped model's 100 rad/s (chosen for the
#: dm_control task's stepped targets) tracks the stroke too loosely for TOLERANCE: the
#: displacement's relative error is about 2.2 / omega^2, 2.2e-4 there (OMEGAS shows it).
OMEGA = 500.0
#: Convergence: servo frequencies (rad/s) at the default N, and N at the default omega.
OMEGAS = (100.0, 200.0, 500.0)
STEPS = (6000, 8000, 12000)
#: Relative difference allowed between MuJoCo's and the reference's displacement per cycle.
TOLERANCE = 1e-4
#: Relative difference allowed against the reference integral of the stroke MuJoCo executed
#: (fitted first harmonics; their fit leaves higher harmonics of a few 1e-7).
EXECUTED_TOLERANCE = 1e-6
#: Momentum drift allowed, relative to the momentum scale M a Omega (an end sphere's shell plus
#: isolated added mass at the stroke's peak rate).
MOMENTUM_TOLERANCE = 1e-8


def stroke(reverse: bool = False, mean: float = 3.0, amp: float = 0.5) -> dict[str, Input]:
    """d12 = mean + amp cos t, d23 = mean + amp sin t (``-amp sin t`` when `reverse`)."""
    phase = math.pi / 2 if reverse else -math.pi / 2
    return {"d12": Sinusoid(amp, 1.0, 0.0, mean), "d23": Sinusoid(amp, 1.0, phase, mean)}


def zero_momentum_start(
    model: mujoco.MjModel, data: mujoco.MjData, inputs: dict[str, Input], t0: float = 0.0
) -> None:
    """The stroke joints on their inputs (value and rate) at `t0`, the middle sphere at x = 0
    moving so that the total linear momentum along x is zero.

    ``x`` translates every body and every sphere centre, so its generalized momentum
    dL/dx' = [(M + A_q) q']_x is the total momentum along x (bodies plus fluid impulse)."""
    mujoco.mj_resetData(model, data)
    data.time = t0
    for joint, inp in inputs.items():
        data.qpos[model.joint(joint).qposadr[0]] = inp.value(t0)
        data.qvel[model.joint(joint).dofadr[0]] = inp.rate(t0)
    inertia = generalized_inertia(model, data)
    x = model.joint("x").dofadr[0]
    others = np.setdiff1d(np.arange(model.nv), [x])
    data.qvel[x] = -inertia[x, others] @ data.qvel[others] / inertia[x, x]


@dataclass
class SwimmerRun:
    """A MuJoCo run sampled SAMPLES_PER_CYCLE times per cycle: centre and middle-sphere x,
    total momentum along x; ``per_cycle`` are the centre's displacements over whole cycles."""

    omega: float
    timestep: float
    t: np.ndarray
    centre: np.ndarray
    middle: np.ndarray
    momentum: np.ndarray
    stroke: dict[str, np.ndarray]

    def _cycle_ends(self, values: np.ndarray) -> np.ndarray:
        return values[::SAMPLES_PER_CYCLE]

    @property
    def per_cycle(self) -> np.ndarray:
        return np.diff(self._cycle_ends(self.centre))

    @property
    def per_cycle_middle(self) -> np.ndarray:
        return np.diff(self._cycle_ends(self.middle))


def run_swimmer(
    cycles: int,
    omega: float = OMEGA,
    steps_per_cycle: int = STEPS_PER_CYCLE,
    inputs: dict[str, Input] | None = None,
    progress: Progress = None,
) -> SwimmerRun:
    """RK4 run of the swimmer (servo frequency `omega`, h = 2 pi / `steps_per_cycle`) over
    `cycles` stroke cycles from the zero-momentum start; the servos follow `inputs` through the
    rollout's control callback, evaluated at each RK4 stage's own time."""
    if steps_per_cycle % SAMPLES_PER_CYCLE:
        raise ValueError(f"steps_per_cycle must be a multiple of {SAMPLES_PER_CYCLE}")
    inputs = inputs or stroke()
    model = swimmer3.build_model(omega=omega, timestep=PERIOD / steps_per_cycle, integrator="rk4")
    data = mujoco.MjData(model)
    zero_momentum_start(model, data, inputs)
    run = rollout(
        model,
        inputs,
        cycles * PERIOD,
        sample_every=steps_per_cycle // SAMPLES_PER_CYCLE,
        record_invariants=True,
        data=data,
        progress=progress,
    )
    return SwimmerRun(
        omega=omega,
        timestep=model.opt.timestep,
        t=run.t,
        centre=run.centres[:, :, 0].mean(axis=1),
        middle=run.joint("x"),
        momentum=run.momentum[:, 0],
        stroke={joint: run.joint(joint) for joint in inputs},
    )


def reference_displacement(inputs: dict[str, Input]) -> float:
    """The reference's displacement per cycle Delta of the stroke `inputs` (zero impulse)."""
    mechanism = Mechanism.from_model(swimmer3.build_model(), prescribed=inputs)
    return zero_impulse_displacement(mechanism, PERIOD)


def reference_cycle(inputs: dict[str, Input]) -> tuple[float, np.ndarray]:
    """The reference's displacement per cycle Delta (:func:`zero_impulse_displacement`), and
    its middle-sphere x over one cycle at the SAMPLES_PER_CYCLE + 1 sample times (the same
    zero-impulse flow x' = :func:`zero_momentum_rate`, with dense output)."""
    mechanism = Mechanism.from_model(swimmer3.build_model(), prescribed=inputs)
    delta = zero_impulse_displacement(mechanism, PERIOD)
    t = np.linspace(0.0, PERIOD, SAMPLES_PER_CYCLE + 1)
    flow = solve_ivp(
        lambda s, y: [zero_momentum_rate(mechanism, s, float(y[0]))],
        (0.0, PERIOD), [0.0], method="DOP853", t_eval=t, rtol=1e-12, atol=1e-14,
    )  # fmt: skip
    if flow.status != 0:
        raise RuntimeError(f"reference zero-impulse flow failed: {flow.message}")
    return delta, flow.y[0]


def reference_centre(t: np.ndarray, delta: float, cycle_x: np.ndarray, inputs) -> np.ndarray:
    """The reference centre x + (d23 - d12)/3 at sample times `t`: the stroke is periodic and
    the dynamics translation invariant, so x(t + 2 pi) = x(t) + Delta."""
    k = np.rint(t / (PERIOD / SAMPLES_PER_CYCLE)).astype(int)
    x = cycle_x[k % SAMPLES_PER_CYCLE] + (k // SAMPLES_PER_CYCLE) * delta
    d12 = np.array([inputs["d12"].value(s) for s in t])
    d23 = np.array([inputs["d23"].value(s) for s in t])
    return x + (d23 - d12) / 3.0


def executed_stroke(run: SwimmerRun, cycle: int = 1) -> dict[str, Input]:
    """The stroke MuJoCo executed over cycle `cycle` (0-based): each joint's first harmonic,
    ``c0 + a cos(t + phi)``, fitted by least squares to its samples over that cycle."""
    lo = cycle * SAMPLES_PER_CYCLE
    t = run.t[lo : lo + SAMPLES_PER_CYCLE]
    basis = np.column_stack([np.ones_like(t), np.cos(t), np.sin(t)])
    fitted: dict[str, Input] = {}
    for joint, q in run.stroke.items():
        c0, c1, c2 = np.linalg.lstsq(basis, q[lo : lo + SAMPLES_PER_CYCLE], rcond=None)[0]
        fitted[joint] = Sinusoid(math.hypot(c1, c2), 1.0, math.atan2(-c2, c1), c0)
    return fitted


def _relative(run: SwimmerRun, delta: float) -> float:
    """Largest relative difference of the run's per-cycle displacements from `delta`."""
    return float(np.max(np.abs(run.per_cycle - delta)) / abs(delta))


def swimmer3_scenario(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """(d) Three-sphere swimmer: displacement per stroke cycle against the geometric phase."""
    inputs = stroke()
    cycles = max(2, int(round(CYCLES * horizon)))

    def part(lo: float, hi: float) -> Progress:
        return None if progress is None else (lambda f: progress(lo + (hi - lo) * f))

    main = run_swimmer(cycles, inputs=inputs, progress=part(0.0, 0.5))
    delta, cycle_x = reference_cycle(inputs)
    reference = reference_centre(main.t, delta, cycle_x, inputs)
    tasks = [(w, STEPS_PER_CYCLE) for w in OMEGAS] + [(main.omega, n) for n in STEPS]
    second: dict[tuple[float, int], float] = {}
    for i, (w, n) in enumerate(tasks):
        if (w, n) in second:
            continue
        lo = 0.5 + 0.5 * i / len(tasks)
        run = main if (w, n) == (main.omega, STEPS_PER_CYCLE) else run_swimmer(
            2, w, n, inputs, part(lo, lo + 0.5 / len(tasks))
        )  # fmt: skip
        # the second cycle: past the servo's start-up transient, as every later cycle
        second[(w, n)] = float((run.per_cycle[1] - delta) / delta)
    conv_omega = {w: second[(w, STEPS_PER_CYCLE)] for w in OMEGAS}
    conv_h = {PERIOD / n: second[(main.omega, n)] for n in STEPS}
    rel = _relative(main, delta)
    executed = executed_stroke(main)
    delta_executed = reference_displacement(executed)
    rel_executed = float(abs(main.per_cycle[1] - delta_executed) / abs(delta_executed))
    amplitude = np.mean([inp.amplitude for inp in executed.values()])  # type: ignore[attr-defined]
    scale = swimmer3.stroke_inertia() * 1.5 * 0.5  # (2/3 M)(3/2) = M, times a Omega
    drift = float(np.max(np.abs(main.momentum - main.momentum[0])))
    coefficient = float(np.median([v * w**2 for w, v in conv_omega.items()]))
    figure = _figure(out, main, reference, delta, conv_omega, conv_h)
    if progress is not None:
        progress(1.0)
    mid = main.per_cycle_middle
    notes = [
        f"MuJoCo (RK4, h = 2 pi/{STEPS_PER_CYCLE} = {main.timestep:.4g}, stroke servos omega = "
        f"{main.omega:g} rad/s, critically damped, velocity feed-forward) over {cycles} cycles "
        f"from zero total momentum: the centre (mean of the three sphere centres) advances "
        f"{np.mean(main.per_cycle):.7f} per cycle (cycles range {main.per_cycle.min():.7f} to "
        f"{main.per_cycle.max():.7f}); the reference's zero-impulse integral gives "
        f"{delta:.7f}: relative difference {rel:.2e} (tolerance {TOLERANCE:g}). The middle "
        f"sphere: {mid[0]:.7f} in the first cycle (servo start-up), {mid[1:].mean():.7f} after.",
        "The residual is the servos' tracking error: with velocity feed-forward the stroke "
        "overshoots the command by about |d''|/omega^2, and the displacement, quadratic in the "
        "amplitude, follows (the sweeps measure the second cycle, past the servos' start-up; "
        "the headline is the largest over all cycles, the first included): relative "
        f"difference = {coefficient:.2f}/omega^2 "
        f"(omega = {', '.join(f'{w:g}' for w in conv_omega)}: "
        f"{', '.join(f'{v:.2e}' for v in conv_omega.values())}). Refining h moves it by "
        f"{np.ptp(list(conv_h.values())):.1e} at most "
        f"({', '.join(f'{v:.4e}' for v in conv_h.values())} for h = "
        f"{', '.join(f'{h:.3g}' for h in conv_h)}): the difference is physical (the servo), not "
        f"integration error. The shipped model's servos (omega = {swimmer3.SERVO_OMEGA:g} "
        "rad/s, soft enough for the dm_control task's stepped targets at h = "
        f"{swimmer3.TIMESTEP:g}) would miss the tolerance "
        f"({conv_omega.get(swimmer3.SERVO_OMEGA, math.nan):.2e}); this run uses "
        f"{main.omega:g} rad/s. The stroke MuJoCo executed (each joint's first harmonic "
        f"fitted over the second cycle) has amplitude 0.5 + {amplitude - 0.5:.2e}; the reference's "
        f"zero-impulse integral of that executed stroke is {delta_executed:.8f}, within "
        f"{rel_executed:.1e} (relative) of MuJoCo's second cycle.",
        f"Total linear momentum along x (bodies plus fluid impulse) drifts by {drift:.2e} "
        f"({drift / scale:.1e} of M a Omega = {scale:.3g}).",
    ]
    return ScenarioResult(
        name="swimmer3",
        title="(d) Three-sphere swimmer - displacement per stroke cycle",
        metrics={
            "displacement_per_cycle": Metric(
                rel,
                TOLERANCE,
                f"centre displacement per cycle vs zero-impulse reference: max relative "
                f"difference over {cycles} cycles",
                compared=len(main.per_cycle),
            ),
            "executed_stroke": Metric(
                rel_executed,
                EXECUTED_TOLERANCE,
                "second-cycle displacement vs reference integral of the executed stroke "
                "(fitted first harmonics): relative difference",
                compared=len(main.per_cycle),
            ),
            "momentum_drift": Metric(
                drift / scale,
                MOMENTUM_TOLERANCE,
                "total linear momentum drift / (M a Omega)",
                compared=len(main.t) - 1,
            ),
        },
        figure=figure,
        data=_data(main, reference, delta, conv_omega, conv_h, drift)
        | {"executed_stroke": {"reference": delta_executed, "amplitude": float(amplitude)}},
        notes=notes,
    )


def _data(main, reference, delta, conv_omega, conv_h, drift) -> dict[str, object]:
    every = max(1, int(round(0.5 / (PERIOD / SAMPLES_PER_CYCLE))))
    return {
        "t": main.t[::every].tolist(),
        "mujoco": {
            "centre": main.centre[::every].tolist(),
            "middle": main.middle[::every].tolist(),
        },
        "reference": {"centre": reference[::every].tolist()},
        "per_cycle": {
            "mujoco_centre": main.per_cycle.tolist(),
            "mujoco_middle": main.per_cycle_middle.tolist(),
            "reference": delta,
        },
        "convergence": {
            "omega": {f"{w:g}": v for w, v in conv_omega.items()},
            "timestep": {f"{h:.6g}": v for h, v in conv_h.items()},
        },
        "momentum_drift": drift,
        "parameters": {
            "R": 1.0,
            "rho": 1.0,
            "shell": 1.0,
            "stroke": "d12 = 3 + 0.5 cos t, d23 = 3 + 0.5 sin t",
            "omega": main.omega,
            "damping_ratio": swimmer3.SERVO_DAMPING_RATIO,
            "timestep": main.timestep,
            "integrator": "rk4",
        },
    }


def _label_ticks(ax, values: np.ndarray, fmt: str) -> None:
    """x ticks at `values` only (log axes otherwise crowd their minor labels)."""
    from matplotlib.ticker import NullFormatter

    ax.set_xticks(values, [fmt.format(v) for v in values])
    ax.xaxis.set_minor_formatter(NullFormatter())


def _figure(out, main, reference, delta, conv_omega, conv_h) -> Path:
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(9, 7))
    grid = fig.add_gridspec(2, 3)
    ax = fig.add_subplot(grid[0, :])
    ax.plot(main.t, main.centre - main.centre[0], color="tab:blue", lw=1.0, label="MuJoCo")
    ax.plot(main.t, reference - reference[0], "--", color="k", lw=0.7, label="reference")
    ends = main.t[::SAMPLES_PER_CYCLE]
    ax.step(ends, delta * np.arange(len(ends)), where="post", color="tab:red", lw=0.8,
            label=r"reference $k\,\Delta$ (zero-impulse integral per cycle)")  # fmt: skip
    ax.plot(ends, main.centre[::SAMPLES_PER_CYCLE] - main.centre[0], "o", color="tab:blue", ms=4,
            label="MuJoCo at cycle ends")  # fmt: skip
    ax.set_xlabel("t")
    ax.set_ylabel("displacement of the centre")
    ax.set_title(f"Three-sphere swimmer: {delta:.5f} per stroke cycle")
    ax.legend(fontsize=7, loc="upper left")

    ax = fig.add_subplot(grid[1, 0])
    w = np.array(list(conv_omega))
    ax.loglog(w, np.abs(list(conv_omega.values())), "o-", label="MuJoCo")
    ax.loglog(w, abs(conv_omega[w[0]]) * (w[0] / w) ** 2, ":", color="grey", label=r"$\omega^{-2}$")
    ax.axhline(TOLERANCE, color="tab:red", lw=0.6, ls="-.", label="tolerance")
    _label_ticks(ax, w, "{:g}")
    ax.set_xlabel(r"servo $\omega$ (rad/s)")
    ax.set_ylabel("relative difference per cycle")
    ax.legend(fontsize=7)

    ax = fig.add_subplot(grid[1, 1])
    h = np.array(list(conv_h))
    ax.semilogx(h, list(conv_h.values()), "s-", color="tab:green")
    ax.axhline(TOLERANCE, color="tab:red", lw=0.6, ls="-.")
    ax.set_ylim(0, 1.5 * TOLERANCE)
    _label_ticks(ax, h, "{:.2g}")
    ax.set_xlabel(f"h (omega = {main.omega:g} rad/s)")
    ax.set_ylabel("relative difference per cycle")

    ax = fig.add_subplot(grid[1, 2])
    ax.plot(main.t, main.momentum - main.momentum[0], color="tab:purple", lw=0.8)
    ax.set_xlabel("t")
    ax.set_ylabel(r"$p_x(t) - p_x(0)$")
    return save_figure(fig, out / "swimmer3.png")
