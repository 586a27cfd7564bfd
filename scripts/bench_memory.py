"""Memory: peak RSS of a sweep against its number of points, and of many live environments.

    .venv/bin/python scripts/bench_memory.py [--points 1000 10000] [--T 5] [--horizons 30 120] \
        [--envs 100 300 1000] [--task line-hold] [--out results/bench_memory.md]

Every measurement runs in a fresh subprocess (``--child``), so each starts clean; RSS is read
from ``/proc/self/status`` (VmRSS: resident now; VmHWM: the peak) after the imports and a
warm-up (the baseline), and again at the end.

1. A sweep of N points (line_hold, omega x k: 1,000 = 40 x 25, 10,000 = 100 x 100; ``--T`` s
   each, Euler at h = 1e-3, 2 rollout threads, chunks of 40) run by ``run_sweep`` into a fresh
   output directory: rows are streamed to ``results.csv`` chunk by chunk and the heatmap is
   drawn at the end. Target (issue 12): peak RSS flat in N; the growth per point is reported
   (what the returned rows and the heatmap keep in memory).
   Then one chunk (40 points, 10 x 4) at each of ``--horizons`` seconds: what a chunk holds per
   simulated step (comparisons.sweeps.segments: the states of one segment, the trace of every
   step), the slope of its peak RSS against T.
2. N live environments of ``--task`` (N = 100, 300, 1000), each reset and stepped once, all kept
   alive, with the fluid and without it (``hydro_plugin.envs.base.without_fluid``), and as
   plain MjModel + MjData pairs of the task's model (what MuJoCo itself needs). Target:
   linear in N; the per-environment cost is the slope of a least-squares line through the
   points, with the largest deviation from it.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

KB = 1024.0
LABELS = {
    "fluid": "env, fluid",
    "bare": "env, fluid removed",
    "mujoco": "MjModel + MjData only (fluid)",
}


def rss() -> dict[str, float]:
    """VmRSS and VmHWM of this process, in MiB."""
    fields = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            fields[key] = float(value.split()[0]) / KB
    return fields


def grid_of(points: int) -> dict[str, list[float]]:
    """omega x k with about `points` points (40 x 25 for 1000, 100 x 100 for 10000)."""
    n_k = 4 if points < 100 else 25 if points <= 1000 else int(round(math.sqrt(points)))
    n_omega = max(1, points // n_k)
    return {
        "omega": [float(w) for w in np.linspace(2.6, 4.0, n_omega)],
        "k": [float(k) for k in np.linspace(20.0, 60.0, n_k)],
    }


def child_sweep(points: int, T: float) -> dict[str, float]:
    from comparisons import sweeps

    numerics = sweeps.Numerics(T=T)
    sweeps.run_chunk(sweeps.points(grid={"omega": [3.0, 3.2]}), numerics, 2)  # warm-up
    sweeps.clear_models()
    base = rss()
    grid = grid_of(points)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = sweeps.run_sweep(grid, Path(tmp), numerics=numerics, threads=2, progress=False)
        wall = time.perf_counter() - t0
        csv_mb = (Path(tmp) / "results.csv").stat().st_size / KB / KB
    assert not result.flagged, result.flagged[:1]
    end = rss()
    return {
        "n": len(result.rows),
        "base_rss": base["VmRSS"],
        "base_hwm": base["VmHWM"],
        "end_rss": end["VmRSS"],
        "peak": end["VmHWM"],
        "wall": wall,
        "csv_mb": csv_mb,
    }


def child_envs(n: int, task: str, kind: str) -> dict[str, float]:
    import mujoco

    from hydro_plugin import envs
    from hydro_plugin.envs.base import without_fluid

    xml = envs.load(task, {"random": 0}).physics._source[0]  # the task's MJCF

    def make(seed: int):
        if kind == "mujoco":  # the floor: the task's MjModel and MjData, no dm_control
            model = mujoco.MjModel.from_xml_string(xml)
            data = mujoco.MjData(model)
            mujoco.mj_step(model, data)
            return model, data
        env = envs.load(task, {"random": seed})
        if kind == "bare":
            without_fluid(env)
        env.reset()
        env.step(np.zeros(env.action_spec().shape))
        return env

    make(0)  # warm-up
    base = rss()
    live = [make(i) for i in range(n)]
    end = rss()
    assert len(live) == n
    return {"n": n, "base_rss": base["VmRSS"], "end_rss": end["VmRSS"], "peak": end["VmHWM"]}


def run_child(*args: str) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--child", *args]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--T", type=float, default=5.0, help="simulated seconds per sweep point")
    parser.add_argument("--horizons", type=float, nargs="*", default=[30.0, 120.0])
    parser.add_argument("--envs", type=int, nargs="+", default=[100, 300, 1000])
    parser.add_argument("--task", default="line-hold")
    parser.add_argument("--out", type=Path, default=Path("results/bench_memory.md"))
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        kind, *rest = args.child
        if kind == "sweep":
            result = child_sweep(int(rest[0]), float(rest[1]))
        else:
            result = child_envs(int(rest[0]), rest[1], rest[2])
        print(json.dumps(result))
        return

    rows = ["# Memory (scripts/bench_memory.py)", "", machine_line(), ""]
    rows += [
        f"Sweeps (line_hold, T = {args.T:g} s per point, 2 threads, chunks of 40, into a fresh "
        "directory, heatmap included), each in a fresh process; MiB",
        "",
        "| points | baseline RSS | peak RSS | peak - baseline | RSS at the end | CSV MiB | "
        "wall s |",
        "|---|---|---|---|---|---|---|",
    ]
    sweeps_done = []
    fits: list[str] = []
    for n in args.points:
        r = run_child("sweep", str(n), str(args.T))
        sweeps_done.append(r)
        rows.append(
            f"| {r['n']} | {r['base_rss']:.0f} | {r['peak']:.0f} | {r['peak'] - r['base_rss']:.0f} "
            f"| {r['end_rss']:.0f} | {r['csv_mb']:.2f} | {r['wall']:.0f} |"
        )
        print(rows[-1], flush=True)
    if len(sweeps_done) >= 2:
        a, b = sweeps_done[0], sweeps_done[-1]
        per = (b["peak"] - a["peak"]) * KB / (b["n"] - a["n"])
        rows += ["", f"Peak growth from {a['n']} to {b['n']} points: {per:.2f} KiB per point."]
    if args.horizons:
        rows += [
            "",
            "One chunk of 40 points against the horizon T (each in a fresh process); MiB",
            "",
            "| T s | steps | peak - baseline | wall s |",
            "|---|---|---|---|",
        ]
        from comparisons.sweeps import Numerics  # child_sweep's numerics

        chunks = []
        for T in args.horizons:
            r = run_child("sweep", "40", str(T))
            chunks.append((Numerics(T=T).nstep, r))
            rows.append(
                f"| {T:g} | {chunks[-1][0]} | {r['peak'] - r['base_rss']:.0f} | {r['wall']:.0f} |"
            )
            print(rows[-1], flush=True)
        if len(chunks) >= 2:
            (n0, a), (n1, b) = chunks[0], chunks[-1]
            per = (b["peak"] - a["peak"]) * KB * KB / ((n1 - n0) * a["n"])
            rows += [
                "",
                f"Peak growth from T = {args.horizons[0]:g} to {args.horizons[-1]:g} s: "
                f"{per:.0f} bytes per step and point.",
            ]
    rows += [
        "",
        f"Live environments ({args.task}, each reset and stepped once, all alive), each count in "
        "a fresh process; MiB; fluid removed: hydro_plugin.envs.base.without_fluid; "
        "MjModel + MjData only: the task's model compiled and stepped once, no dm_control",
        "",
        "| environments | what | RSS | RSS - baseline | per environment |",
        "|---|---|---|---|---|",
    ]
    for kind in ("fluid", "bare", "mujoco"):
        live = []
        for n in args.envs:
            r = run_child("envs", str(n), args.task, kind)
            live.append(r)
            extra = r["end_rss"] - r["base_rss"]
            rows.append(
                f"| {n} | {LABELS[kind]} | {r['end_rss']:.0f} | "
                f"{extra:.0f} | {extra * KB / n:.0f} KiB |"
            )
            print(rows[-1], flush=True)
        if len(live) >= 2:
            counts = np.array([r["n"] for r in live], dtype=float)
            extra = np.array([r["end_rss"] - r["base_rss"] for r in live])
            slope, intercept = np.polyfit(counts, extra, 1)
            worst = float(np.max(np.abs(extra - (slope * counts + intercept))))
            fits.append(
                f"- {kind}: {slope * KB:.0f} KiB per environment + {intercept:.1f} MiB; largest "
                f"deviation from the line {worst:.1f} MiB"
            )
    rows += ["", "Least-squares lines through (environments, RSS - baseline):", "", *fits]
    publish(rows, args.out)


if __name__ == "__main__":
    main()
