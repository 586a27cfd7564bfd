"""Time a 1000-point sweep: 40 x 25 (omega x k) line_hold rollouts of 30 s each.

    PYTHONPATH=. .venv/bin/python scripts/bench_sweep.py [--threads 2] [--T 30] [--out DIR]
    PYTHONPATH=. .venv/bin/python scripts/bench_sweep.py --accuracy

Runs :func:`comparisons.sweeps.run_sweep` (Euler, h = 1e-3, the fluid engine plugin, threaded
``mujoco.rollout``) from an empty output directory (a temporary one unless ``--out`` is given)
and prints the total wall time and rollouts per second, everything included: building the 25
models, the controls, the rollouts, the measurements, the CSV and the heatmap. The first chunk
also pays for loading numba's cached plugin code; ``--warmup`` runs one small chunk first.

``--accuracy`` instead measures the timestep's effect on the drift rate at six points: Euler at
5e-4 (the project's default), 1e-3 (the sweeps' default) and 2e-3, and RK4 (whose control
``mujoco.rollout`` holds over each step) at 1e-3 and 2e-3, against the independent reference
(``comparisons.reference.integrate``, rtol 1e-10, sampled every 1e-3 s and measured the same way).
The servo is the models' physical 500 rad/s at every step, so Euler at 2e-3 (omega h = 1) is
refused as unstable and reported so.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from comparisons import sweeps

ACCURACY_POINTS = [(2.6, 45.0), (2.9, 45.0), (3.2, 45.0), (3.6, 45.0), (2.5, 30.0), (4.0, 60.0)]


def accuracy(T: float) -> None:
    from comparisons import reference
    from comparisons.inputs import Sinusoid
    from comparisons.systems import reference_positions, reference_system

    points = [dict(sweeps.LINE_HOLD_PARAMETERS, omega=w, k=k) for w, k in ACCURACY_POINTS]
    truth = []
    h_ref = 1e-3
    t = h_ref * np.arange(int(round(T / h_ref)) + 1)
    for p in points:
        config = sweeps.line_hold_config(p, sweeps.Numerics(T=T))
        inputs = {"xi1": Sinusoid(p["amplitude"], p["omega"])}
        sol = reference.integrate(
            reference_system(config, inputs), t, p0=reference_positions(config)
        )
        truth.append(sweeps.drift_rate(sol.p[:, 1, 0] - sol.p[:, 0, 0], h_ref, p["omega"]))
    print(f"drift rates over T = {T:g} s; (relative error vs reference), [absolute error]")
    print(
        "reference        "
        + " ".join(
            f"w={w:g},k={k:g}: {r:+.4e}" for (w, k), r in zip(ACCURACY_POINTS, truth, strict=True)
        )
    )
    for integrator, h in [
        ("euler", 5e-4),
        ("euler", 1e-3),
        ("euler", 2e-3),
        ("rk4", 1e-3),
        ("rk4", 2e-3),
    ]:
        numerics = sweeps.Numerics(T=T, timestep=h, integrator=integrator)
        start = time.perf_counter()
        rows = sweeps.run_chunk(points, numerics)
        wall = (time.perf_counter() - start) / len(points)
        refused = [r for r in rows if r["status"] == "invalid"]
        if refused:  # e.g. a step past the servo's stability (mjcf.config.max_servo_omega_h)
            print(f"{integrator:5s} h={h:<7g} refused: {refused[0]['reason']}")
            continue
        rel = [(r["drift_rate"] - x) / abs(x) for r, x in zip(rows, truth, strict=True)]
        err = [abs(r["drift_rate"] - x) for r, x in zip(rows, truth, strict=True)]
        print(
            f"{integrator:5s} h={h:<7g} {wall:.3f} s/point  max rel {max(map(abs, rel)):.1e}  "
            f"max abs {max(err):.1e}  "
            + " ".join(f"{r['drift_rate']:+.4e}({e:+.0e})" for r, e in zip(rows, rel, strict=True))
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--omega", type=sweeps.parse_axis, default=sweeps.parse_axis("2:4:40"))
    parser.add_argument("--k", type=sweeps.parse_axis, default=sweeps.parse_axis("20:60:25"))
    parser.add_argument("--T", type=float, default=30.0)
    parser.add_argument("--timestep", type=float, default=1e-3)
    parser.add_argument("--integrator", default="euler")
    parser.add_argument("--threads", type=int, default=None, help="default: all CPUs")
    parser.add_argument("--chunk-size", type=int, default=40)
    parser.add_argument("--out", type=Path, default=None, help="default: a temporary directory")
    parser.add_argument("--warmup", action="store_true", help="run a 2-point chunk first")
    parser.add_argument("--accuracy", action="store_true", help="the timestep's effect instead")
    args = parser.parse_args()
    if args.accuracy:
        accuracy(args.T)
        return
    numerics = sweeps.Numerics(T=args.T, timestep=args.timestep, integrator=args.integrator)
    threads = args.threads or os.cpu_count()
    n = len(args.omega) * len(args.k)
    print(
        f"{len(args.omega)} x {len(args.k)} = {n} rollouts of {args.T:g} s "
        f"({numerics.nstep} steps of {args.timestep:g} s, {args.integrator}), "
        f"{threads} threads, {os.cpu_count()} CPUs visible, load average "
        + " ".join(f"{v:.2f}" for v in os.getloadavg())
    )
    if args.warmup:
        sweeps.run_chunk(sweeps.points(grid={"omega": [3.0, 3.2]}), numerics, threads)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        start = time.perf_counter()
        result = sweeps.run_sweep(
            {"omega": args.omega, "k": args.k},
            out,
            numerics=numerics,
            threads=threads,
            chunk_size=args.chunk_size,
        )
        total = time.perf_counter() - start
    rates = result.column("drift_rate")
    print(
        f"total {total:.1f} s ({result.wall_s:.1f} s in the chunks), {n / total:.1f} rollouts/s; "
        f"{result.computed} computed, {int(np.sum(rates < 0))} attracting, "
        f"{int(np.sum(np.isnan(rates)))} without a drift rate; load average now "
        + " ".join(f"{v:.2f}" for v in os.getloadavg())
    )


if __name__ == "__main__":
    main()
