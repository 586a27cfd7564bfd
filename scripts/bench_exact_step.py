"""Cost of a MuJoCo step with the ``exact`` variant for N >= 3 spheres (issue 11, item "Cost").

    .venv/bin/python scripts/bench_exact_step.py [--counts 3 4 8] [--out FILE.md]

Equal unit spheres (rho = 1, shell mass 2) on a line (N = 3), a square (N = 4) and a cube
(N = 8) of side 2.5 radii, each on three slide joints with springs (stiffness 3), Euler at
h = 1e-3, released from a small displacement at rest, so the steps follow a smooth bounded path
as a run does (the many-body solve warm-starts from the last two steps). For each declared
``tolerance`` the plugin picks the degree L at qpos0 (hydro_plugin.manybody_degree); the table
gives L, the microseconds per ``mj_step`` (median of interleaved repeats) and the ratio to the
``paper`` variant of the same model measured in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np
from bench_manybody import configuration  # scripts/ is on sys.path when a script runs
from report import machine_line, publish

import hydro_plugin  # noqa: F401  (registers the plugin)
from mjcf.spring_spheres import spring_spheres_xml

TOLERANCES = (1e-4, 1e-6, 1e-8)


def fresh(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:] = 0.1 * np.sin(np.arange(model.nq) + 1.0)
    mujoco.mj_forward(model, data)
    return data


def us_per_step(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return 1e6 * (time.perf_counter() - t0) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[3, 4, 8])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=float, default=0.5, help="seconds per measurement")
    parser.add_argument("--out", type=Path, default=Path("results/bench_exact_step.md"))
    args = parser.parse_args()
    lines = [
        "# `exact` with N >= 3 spheres: microseconds per mj_step (scripts/bench_exact_step.py)",
        "",
        f"{machine_line()}. Unit spheres, side 2.5 R, three slide "
        "joints each with springs, Euler h = 1e-3 (one fluid evaluation per step); median of "
        f"{args.repeats} interleaved repeats, each about {args.budget:g} s; `paper` is the same "
        "model with the paper's pairwise coefficients, measured in the same run.",
        "",
        "| N | nv | tolerance | L | us per step (exact) | us per step (paper) | exact / paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in args.counts:
        centres = configuration(n, 2.5)
        declared = {"paper": ("paper", 1e-6), **{tol: ("exact", tol) for tol in TOLERANCES}}
        models = {
            key: mujoco.MjModel.from_xml_string(spring_spheres_xml(centres, v, t, stiffness=3.0))
            for key, (v, t) in declared.items()
        }
        steps = {}
        for key, model in models.items():  # compile, tables, and a step count per budget
            data = fresh(model)
            steps[key] = max(5, int(args.budget / (1e-6 * us_per_step(model, data, 3))))
        times: dict = {key: [] for key in models}
        for _ in range(args.repeats):
            for key, model in models.items():
                times[key].append(us_per_step(model, fresh(model), steps[key]))
        paper = statistics.median(times["paper"])
        for tol in TOLERANCES:
            L = hydro_plugin.check(models[tol]).degree
            us = statistics.median(times[tol])
            lines.append(f"| {n} | {models[tol].nv} | {tol:g} | {L} | {us:.0f} | {paper:.0f} | "
                         f"{us / paper:.0f} |")  # fmt: skip
            print(lines[-1], flush=True)
    publish(lines, args.out)


if __name__ == "__main__":
    main()
