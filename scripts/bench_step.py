"""Cost of the fluid engine plugin: per step, in threaded rollouts, in mujoco.batch.

    .venv/bin/python scripts/bench_step.py [--steps 4000] [--repeats 9] [--out FILE.md]

Every figure compares the same model with the fluid and without it (``builder.remove_fluid``:
the plugin and its tags removed, the bodies' masses kept), measured side by side in one run:

1. microseconds per ``mj_step`` (interleaved repeats from a fresh state; median and fastest
   repeat) on the four paper models, line_compliant with RK4, and three spheres;
2. threaded ``mujoco.rollout`` on 1 and 2 threads: the speed-up (the plugin takes no GIL), with
   the cores the shared machine gave two busy processes before and after (report.cores_available);
3. ``mujoco.batch.Batch`` steps per second with 2 threads on line_compliant;
4. a step with active constraints (a rigid rod between the spheres, issue 10) against the same
   fluid model without the rod;
5. the two-sphere ``exact`` variant against ``paper`` on the paper models (issue 11).

Targets (issue 8): fluid/bare <= 1.3 on the paper models and <= 1.6 on three spheres; rollout
speed-up on 2 threads >= 1.8; Batch throughput with the fluid >= 0.7 x bare. Issue 10: a
constrained fluid step <= 3 x an unconstrained fluid step. Issue 11: exact <= 1.5 x paper.
The table is printed and written to --out (markdown) with the machine it ran on.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
from mujoco import batch, rollout
from report import cores_available, machine_line, publish  # scripts/ is on sys.path

import hydro_plugin  # noqa: F401  (registers the plugin)
import mjcf
from mjcf import builder
from mjcf.paper import PAPER_MODELS


def three_spheres_spec() -> mujoco.MjSpec:
    config = builder.planar(rho=1.3, R=(2.0, 1.5), positions=((-4.0, 0.0), (4.0, 1.0)))
    spec = builder.build_spec(config)
    builder.add_fluid_sphere(spec, "sphere3", R=1.0, position=(0.0, 7.0), m=5.0)
    return spec


def model_pairs() -> dict[str, tuple[mujoco.MjModel, mujoco.MjModel]]:
    """name -> (with fluid, without fluid)."""
    specs = {name: mujoco.MjSpec.from_file(str(mjcf.path(name))) for name in mjcf.MODEL_NAMES}
    specs["line_compliant (RK4)"] = builder.build_spec(builder.line_compliant(integrator="rk4"))
    specs["three_spheres"] = three_spheres_spec()
    return {
        name: (spec.compile(), builder.remove_fluid(spec.copy()).compile())
        for name, spec in specs.items()
    }


def start(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_resetData(model, data)
    data.qvel[:] = np.linspace(-0.4, 0.5, model.nv)
    data.ctrl[:] = 0.2


def us_per_step(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    start(model, data)
    mujoco.mj_step(model, data)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, steps)
    return 1e6 * (time.perf_counter() - t0) / steps


def interleaved(
    models: dict[str, mujoco.MjModel], steps: int, repeats: int
) -> tuple[dict[str, float], dict[str, float]]:
    """Median and fastest us per mj_step of each model, its repeats interleaved with the
    others' (so a change in the machine's load falls on all of them alike)."""
    datas = {key: mujoco.MjData(model) for key, model in models.items()}
    times: dict[str, list[float]] = {key: [] for key in models}
    for _ in range(repeats):
        for key, model in models.items():
            times[key].append(us_per_step(model, datas[key], steps))
    return (
        {k: statistics.median(v) for k, v in times.items()},
        {k: min(v) for k, v in times.items()},
    )


def bench_steps(steps: int, repeats: int) -> list[str]:
    rows = [
        f"us per mj_step ({repeats} interleaved repeats of {steps} steps; fluid/bare from the "
        "medians, and from the fastest repeats)",
        "",
        "| model | nv | bare | fluid | fluid/bare | (fastest) |",
        "|---|---|---|---|---|---|",
    ]
    for name, (fluid, bare) in model_pairs().items():
        med, best = interleaved({"bare": bare, "fluid": fluid}, steps, repeats)
        rows.append(
            f"| {name} | {fluid.nv} | {med['bare']:.2f} | {med['fluid']:.2f} | "
            f"{med['fluid'] / med['bare']:.2f} | {best['fluid'] / best['bare']:.2f} |"
        )
    return rows


def bench_exact(steps: int, repeats: int) -> list[str]:
    """Issue 11: the two-sphere ``exact`` variant (its tabulated converged coefficients)
    against ``paper`` on each paper model (target: exact <= 1.5 x paper)."""
    rows = [
        "",
        f"two spheres, variant exact against paper: us per mj_step ({repeats} interleaved "
        f"repeats of {steps} steps)",
        "",
        "| model | paper | exact | exact/paper | (fastest) |",
        "|---|---|---|---|---|",
    ]
    for name, make in PAPER_MODELS.items():
        models = {
            variant: builder.build_spec(replace(make(), variant=variant)).compile()
            for variant in ("paper", "exact")
        }
        med, best = interleaved(models, steps, repeats)
        rows.append(
            f"| {name} | {med['paper']:.2f} | {med['exact']:.2f} | "
            f"{med['exact'] / med['paper']:.2f} | {best['exact'] / best['paper']:.2f} |"
        )
    return rows


def initial_states(model: mujoco.MjModel, n: int) -> np.ndarray:
    data = mujoco.MjData(model)
    start(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return np.tile(state, (n, 1))


def bench_rollout(nbatch: int, nstep: int, repeats: int) -> list[str]:
    """Each repeat runs all four (fluid and bare, on 1 and 2 threads) back to back, so that a
    slow spell of a shared machine lands on both terms of a speed-up; the 2-thread pool stays
    alive (``rollout.Rollout``) and the output arrays are reused across repeats."""
    spec = builder.build_spec(builder.line_compliant(damping=0.7))
    models = {"fluid": spec.compile(), "bare": builder.remove_fluid(spec.copy()).compile()}
    rows = [
        "",
        f"threaded mujoco.rollout, damped line_compliant, {nbatch} rollouts x {nstep} steps "
        f"({repeats} interleaved repeats; medians, the speed-up of the medians and the median "
        f"[range] of the per-repeat speed-ups, and of the fastest; {os.cpu_count()} CPUs)",
        "",
        "| variant | 1 thread s | 2 threads s | speed-up | per repeat [range] | (fastest) |",
        "|---|---|---|---|---|---|",
    ]
    runs: dict[tuple[str, int], list[float]] = {(k, t): [] for k in models for t in (1, 2)}
    before = cores_available()
    with rollout.Rollout(nthread=2) as pool:
        jobs = []
        for key, model in models.items():
            initial = initial_states(model, nbatch)
            control = np.full((nbatch, nstep, model.nu), 0.2)
            nstate = initial.shape[1]
            state = np.ones((nbatch, nstep, nstate))  # (written: its pages are in before timing)
            sensordata = np.empty((nbatch, nstep, model.nsensordata))
            for nthread in (1, 2):
                datas = [mujoco.MjData(model) for _ in range(nthread)]
                run = pool.rollout if nthread == 2 else rollout.rollout
                run(model, datas, initial[:2], control[:2, :10])  # warm: compile, pool start
                jobs.append(
                    ((key, nthread), run, (model, datas, initial, control), state, sensordata)
                )
        for _ in range(repeats):
            for name, run, arguments, state, sensordata in jobs:
                t0 = time.perf_counter()
                run(*arguments, state=state, sensordata=sensordata)
                runs[name].append(time.perf_counter() - t0)
    for key in models:
        one, two = runs[(key, 1)], runs[(key, 2)]
        median = statistics.median(one) / statistics.median(two)
        paired = [a / b for a, b in zip(one, two, strict=True)]
        rows.append(
            f"| {key} | {statistics.median(one):.3f} | {statistics.median(two):.3f} | "
            f"{median:.2f} | {statistics.median(paired):.2f} [{min(paired):.2f}, "
            f"{max(paired):.2f}] | {min(one) / min(two):.2f} |"
        )
    rows += [
        "",
        f"Cores the machine gave two concurrent busy processes (an idle 2-core machine: 2), "
        f"before / after: {before:.2f} / {cores_available():.2f}",
    ]
    return rows


def bench_batch(nsim: int, nstep: int, repeats: int) -> list[str]:
    spec = mujoco.MjSpec.from_file(str(mjcf.path("line_compliant")))
    models = {"fluid": spec.compile(), "bare": builder.remove_fluid(spec.copy()).compile()}
    batches, runs = {}, {key: [] for key in models}
    for key, model in models.items():
        batches[key] = batch.Batch(model, nsim, nthread=2)
        batches[key].ctrl = np.full(model.nu, 0.2)
        batches[key].step(nstep=10)
    for _ in range(repeats):  # fluid and bare back to back in each repeat
        for key, b in batches.items():
            t0 = time.perf_counter()
            b.step(nstep=nstep)
            runs[key].append(time.perf_counter() - t0)
    rate = {key: nsim * nstep / statistics.median(runs[key]) for key in models}
    return [
        "",
        f"mujoco.batch.Batch, line_compliant, {nsim} simulations x {nstep} steps, 2 threads "
        f"(median of {repeats} interleaved repeats)",
        "",
        "| bare steps/s | fluid steps/s | fluid/bare |",
        "|---|---|---|",
        f"| {rate['bare']:.3g} | {rate['fluid']:.3g} | {rate['fluid'] / rate['bare']:.2f} |",
    ]


def bench_constraints(steps: int, repeats: int) -> list[str]:
    rows = [
        "",
        f"constrained fluid steps: us per mj_step, spheres R = 2 and 1 with driven masses, a rigid "
        f"rod (tendon equality) against no rod ({repeats} interleaved repeats of {steps} steps)",
        "",
        "| integrator | no rod | rod | rod/no rod |",
        "|---|---|---|---|",
    ]
    for integrator in ("euler", "rk4", "implicitfast"):
        config = builder.line(R=(2.0, 1.0), m=(1.0, 1.0), x0=(-4.0, 2.0))
        spec = builder.build_spec(config)
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        free = spec.compile()
        builder.add_rod(spec, "x1", "x2")
        rod = spec.compile()
        med, _ = interleaved({"free": free, "rod": rod}, steps, repeats)
        data = mujoco.MjData(rod)
        start(rod, data)
        mujoco.mj_step(rod, data)
        assert data.nefc > 0  # the rod acts
        rows.append(
            f"| {integrator} | {med['free']:.2f} | {med['rod']:.2f} | "
            f"{med['rod'] / med['free']:.2f} |"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--out", type=Path, default=Path("results/bench_step.md"))
    args = parser.parse_args()
    rows = ["# Cost of the fluid plugin (scripts/bench_step.py)", "", machine_line(), ""]
    rows += bench_steps(args.steps, args.repeats)
    rows += bench_exact(args.steps, max(3, args.repeats // 2))
    rows += bench_rollout(nbatch=32, nstep=4000, repeats=max(5, args.repeats // 2))
    rows += bench_batch(nsim=64, nstep=500, repeats=max(5, args.repeats // 2))
    rows += bench_constraints(args.steps, max(3, args.repeats // 2))
    publish(rows, args.out)


if __name__ == "__main__":
    main()
