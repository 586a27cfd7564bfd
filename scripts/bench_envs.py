"""dm_control throughput: environment steps per second with the fluid against without it.

    .venv/bin/python scripts/bench_envs.py [--steps 300] [--repeats 9] [--profile] [--out FILE.md]

For every task of ``hydro_plugin.envs.TASK_NAMES`` two environments are built from the same
task (``random=0``): one as shipped, one through ``hydro_plugin.envs.base.without_fluid`` (the
model recompiled with ``mjcf.fluid.remove_fluid``: the same mechanism in vacuum, masses and
ballast kept, the same task, control step and time limit). Both are driven by the same
deterministic action sequence (a sine in every commanded joint, within the action spec), and
``env.step`` is timed in blocks of ``--steps`` control steps, the two environments alternating
block by block (``--repeats`` blocks each, so load on a shared machine hits both alike); an
episode that ends is reset inside the block (resets count). Reported: the median steps per
second of each, the ratio fluid/bare of the medians and its spread (the range of the per-block
ratios), and the part of a control step that is physics: ``physics.step(n_sub_steps)`` alone,
timed the same interleaved way, in microseconds. Target (issue 12): fluid/bare >= 0.8.

Then MuJoCo's own stage timers (``mjData.timer``, always on) split one physics step of each
task, bare and with the fluid, in microseconds: the fluid plugin's ``compute`` runs in the
velocity stage (``mj_passive``), once per evaluation (four per RK4 step), and computes the
actuator forces itself (``hydro_plugin.engine.actuation``; for other actuators it calls
``mj_fwdActuation``, which the actuation timer then counts twice); its step check runs in
``advance``.

``--profile`` adds a cProfile of the fluid environment's ``env.step`` of each task (the top
functions by own time), which says where a control step's time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import os
import pstats
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

from hydro_plugin import envs
from hydro_plugin.envs import base

KINDS = ("bare", "fluid")


def environments(task: str) -> dict[str, base.HydroEnvironment]:
    """bare and fluid environments of `task`, the same seed."""
    return {
        "bare": base.without_fluid(envs.load(task, {"random": 0})),
        "fluid": envs.load(task, {"random": 0}),
    }


def actions(env: base.HydroEnvironment, n: int) -> list[np.ndarray]:
    """A deterministic sine in every commanded joint, clipped to the action spec."""
    spec = env.action_spec()
    dt = env.control_timestep()
    phases = np.linspace(0.0, math.pi, spec.shape[0])
    amplitude = 0.7 * np.minimum(-spec.minimum, spec.maximum)
    return [
        np.clip(amplitude * np.sin(3.2 * dt * k + phases), spec.minimum, spec.maximum)
        for k in range(n)
    ]


def steps_per_second(env: base.HydroEnvironment, plan: list[np.ndarray]) -> float:
    t0 = time.perf_counter()
    for action in plan:
        if env.step(action).last():
            env.reset()
    return len(plan) / (time.perf_counter() - t0)


def physics_us(env: base.HydroEnvironment, plan: list[np.ndarray]) -> float:
    """Microseconds of ``physics.step(n_sub_steps)`` per control step (actions set directly)."""
    physics, n = env.physics, env._n_sub_steps
    t0 = time.perf_counter()
    for action in plan:
        physics.set_control(action)
        physics.step(n)
    return 1e6 * (time.perf_counter() - t0) / len(plan)


STAGES = ("STEP", "POSITION", "VELOCITY", "ACTUATION", "CONSTRAINT", "ADVANCE")


def stage_us(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> dict[str, float]:
    """MuJoCo's stage timers over `steps` mj_steps from the current state, us per step."""
    for timer in data.timer:
        timer.duration, timer.number = 0.0, 0
    mujoco.mj_step(model, data, steps)
    return {
        s: 1e6 * data.timer[int(getattr(mujoco.mjtTimer, f"mjTIMER_{s}"))].duration / steps
        for s in STAGES
    }


def stages(task: str, steps: int, repeats: int) -> dict[str, dict[str, float]]:
    """Median stage times per step, bare and fluid, interleaved, under a constant action."""
    pair = environments(task)
    for env in pair.values():
        env.reset()
        env.step(actions(env, 2)[1])
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in KINDS}
    for _ in range(repeats):
        for kind in KINDS:
            physics = pair[kind].physics
            runs[kind].append(stage_us(physics.model.ptr, physics.data.ptr, steps))
    for env in pair.values():
        env.close()
    return {k: {s: statistics.median(r[s] for r in v) for s in STAGES} for k, v in runs.items()}


def measure(task: str, steps: int, repeats: int) -> dict[str, object]:
    pair = environments(task)
    plan = actions(pair["fluid"], steps)
    for env in pair.values():  # warm up (numba's cached code, first episode)
        env.reset()
        steps_per_second(env, plan[:20])
    rate: dict[str, list[float]] = {k: [] for k in KINDS}
    phys: dict[str, list[float]] = {k: [] for k in KINDS}
    for _ in range(repeats):
        for kind in KINDS:
            pair[kind].reset()
            rate[kind].append(steps_per_second(pair[kind], plan))
        for kind in KINDS:
            pair[kind].reset()
            phys[kind].append(physics_us(pair[kind], plan))
    ratios = [f / b for f, b in zip(rate["fluid"], rate["bare"], strict=True)]
    env = pair["fluid"]
    result = {
        "task": task,
        "nv": env.physics.model.nv,
        "n_sub_steps": env._n_sub_steps,
        **{f"{k}_rate": statistics.median(v) for k, v in rate.items()},
        **{f"{k}_phys": statistics.median(v) for k, v in phys.items()},
        "ratio_lo": min(ratios),
        "ratio_hi": max(ratios),
    }
    for e in pair.values():
        e.close()
    return result


def profile(task: str, steps: int, top: int = 12) -> list[str]:
    env = envs.load(task, {"random": 0})
    plan = actions(env, steps)
    env.reset()
    steps_per_second(env, plan[:20])
    env.reset()
    profiler = cProfile.Profile()
    profiler.enable()
    steps_per_second(env, plan)
    profiler.disable()
    env.close()
    text = io.StringIO()
    stats = pstats.Stats(profiler, stream=text).sort_stats("tottime")
    stats.print_stats(top)
    lines = [ln for ln in text.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls"))
    head = ["", f"cProfile of {steps} fluid env.step calls, {task} (top {top} by own time):", ""]
    return head + ["    " + ln for ln in lines[start - 1 : start + 1 + top]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300, help="control steps per timed block")
    parser.add_argument("--repeats", type=int, default=9, help="blocks per environment")
    parser.add_argument("--tasks", nargs="+", default=list(envs.TASK_NAMES))
    parser.add_argument("--profile", action="store_true", help="cProfile the fluid env.step")
    parser.add_argument("--out", type=Path, default=Path("results/bench_envs.md"))
    args = parser.parse_args()
    rows = [
        "# dm_control throughput with and without the fluid (scripts/bench_envs.py)",
        "",
        machine_line(load=True),
        "",
        f"env.step per second: medians of {args.repeats} interleaved blocks of {args.steps} "
        "control steps each (resets included); fluid/bare from the medians, [range of the "
        "per-block ratios]; physics: us of physics.step(n_sub_steps) per control step",
        "",
        "| task | nv | sub-steps | bare steps/s | fluid steps/s | fluid/bare | [range] | "
        "physics bare us | physics fluid us |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for task in args.tasks:
        r = measure(task, args.steps, args.repeats)
        rows.append(
            f"| {task} | {r['nv']} | {r['n_sub_steps']} | {r['bare_rate']:.0f} | "
            f"{r['fluid_rate']:.0f} | {r['fluid_rate'] / r['bare_rate']:.2f} | "
            f"[{r['ratio_lo']:.2f}, {r['ratio_hi']:.2f}] | {r['bare_phys']:.0f} | "
            f"{r['fluid_phys']:.0f} |"
        )
        print(rows[-1], flush=True)
    rows += [
        "",
        f"MuJoCo's stage timers, us per mj_step (median of {args.repeats} interleaved runs of "
        "2000 steps): bare / fluid",
        "",
        "| task | integrator | step | position | velocity (fluid compute) | actuation | advance |",
        "|---|---|---|---|---|---|---|",
    ]
    for task in args.tasks:
        st = stages(task, 2000, args.repeats)
        integrator = mujoco.mjtIntegrator(envs.load(task).physics.model.opt.integrator).name
        cells = " | ".join(
            f"{st['bare'][s]:.2f} / {st['fluid'][s]:.2f}"
            for s in ("STEP", "POSITION", "VELOCITY", "ACTUATION", "ADVANCE")
        )
        rows.append(f"| {task} | {integrator[6:].lower()} | {cells} |")
        print(rows[-1], flush=True)
    rows += ["", "load average at the end " + " ".join(f"{v:.2f}" for v in os.getloadavg())]
    if args.profile:
        for task in args.tasks:
            rows += profile(task, args.steps)
    publish(rows, args.out)


if __name__ == "__main__":
    main()
