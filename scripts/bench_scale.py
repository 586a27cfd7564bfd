"""How the fluid's cost grows with the number of spheres (issue 12, item 1).

    .venv/bin/python scripts/bench_scale.py [--counts 2 4 8 16 32 64] [--out results/bench_scale.md]

A swarm of N spheres (R = 1, shell mass 1, with ballast) on a cubic lattice of spacing 3.5, each
on a free joint and holding an internal mass (mu = 1) on a slide joint driven by a position servo
(omega 200 rad/s, critically damped), in 3-D without gravity. For each N and each integrator
(Euler, RK4, implicitfast) it measures microseconds per mj_step with the fluid (variant "paper")
and bare (``builder.remove_fluid``), interleaved in one run, and fits the growth exponent of the
fluid's own cost (fluid - bare) over the largest counts. Targets (issue 12): fluid / bare <= 1.5
at N = 8 and <= 3 at N = 64.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np
from report import publish  # scripts/ is on sys.path when a script runs

import hydro_plugin  # noqa: F401  (registers the plugin)
from mjcf import fluid
from mjcf.swarm import swarm_spec

INTEGRATORS = ("euler", "rk4", "implicitfast")


def us_per_step(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    mujoco.mj_resetData(model, data)
    data.qvel[:] = np.linspace(-0.1, 0.1, model.nv)
    data.ctrl[:] = 0.3
    mujoco.mj_step(model, data)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, steps)
    return 1e6 * (time.perf_counter() - t0) / steps


def measure(counts: list[int], repeats: int, budget: float) -> list[dict]:
    rows = []
    for n in counts:
        spec = swarm_spec(n)
        for integrator in INTEGRATORS:
            spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
            models = {"fluid": spec.compile(), "bare": fluid.remove_fluid(spec.copy()).compile()}
            datas = {k: mujoco.MjData(v) for k, v in models.items()}
            probe = us_per_step(models["fluid"], datas["fluid"], 5)
            steps = max(5, min(4000, int(budget * 1e6 / max(probe, 1e-3))))
            times: dict[str, list[float]] = {"bare": [], "fluid": []}
            for _ in range(repeats):
                for key in times:
                    times[key].append(us_per_step(models[key], datas[key], steps))
            med = {k: statistics.median(v) for k, v in times.items()}
            rows.append({"n": n, "nv": models["fluid"].nv, "integrator": integrator, **med})
            print(f"N={n:3d} {integrator:12s} bare {med['bare']:10.1f} us  fluid "
                  f"{med['fluid']:10.1f} us  ratio {med['fluid'] / med['bare']:6.2f}", flush=True)
    return rows


def exponent(rows: list[dict], integrator: str) -> float:
    """Growth exponent of the fluid's own cost over the two largest counts."""
    mine = [r for r in rows if r["integrator"] == integrator]
    a, b = mine[-2], mine[-1]
    extra_a, extra_b = a["fluid"] - a["bare"], b["fluid"] - b["bare"]
    return math.log(extra_b / extra_a) / math.log(b["n"] / a["n"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=float, default=0.3, help="seconds per measurement")
    parser.add_argument("--out", type=Path, default=Path("results/bench_scale.md"))
    args = parser.parse_args()
    rows = measure(args.counts, args.repeats, args.budget)
    lines = [
        "# Sphere-count scaling of the fluid plugin (scripts/bench_scale.py)", "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"{platform.system()} {platform.release()}; mujoco {mujoco.__version__}", "",
        "us per mj_step (median of interleaved repeats)", "",
        "| N | nv | integrator | bare | fluid | fluid/bare |", "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['n']} | {r['nv']} | {r['integrator']} | {r['bare']:.1f} | {r['fluid']:.1f} | "
            f"{r['fluid'] / r['bare']:.2f} |"
        )
    if len(args.counts) >= 2:
        lines += ["", "Growth exponent of the fluid's own cost (fluid - bare), largest two N:", ""]
        lines += [f"- {i}: {exponent(rows, i):.2f}" for i in INTEGRATORS]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
