"""Sweeps at the limit: sweep throughput against bare ``mujoco.rollout`` of the same rollouts.

    .venv/bin/python scripts/bench_sweep_limit.py [--T 10] [--repeats 9] [--omegas 10] [--no-dask]
        [--out FILE]

The grid is line_hold's omega (``--omegas``, 10 values in 2.6..4) x k (30, 40, 50, 60): 40 points,
one chunk of the sweep's default 40 (``--omegas 40``: 160 points in 4 chunks, where the sweep's
once-per-sweep costs, such as the first touch of its state array, weigh a quarter), 4 models,
``--T`` s each (10 by default, a third of the sweeps' default 30 s, so that the paths alternate
every second or so and a shared machine's load hits them alike; the sweep's per-point costs
weigh three times more than at 30 s) at the sweeps' default numerics (Euler, h = 1e-3). In one
run, the paths below alternate repeat by repeat (``--repeats``; medians and the range), all on
``--threads`` (2):

- bare ``mujoco.rollout``: the same models with the fluid removed (``mjcf.fluid.remove_fluid``),
  the same initial states and control sequences as the sweep's (``comparisons.sweeps.chunk``),
  one call of 40 rollouts, only the call timed: the physical limit of this design;
- fluid ``mujoco.rollout``: the same call on the fluid models: the plugin's own cost;
- ``mujoco.batch.Batch`` (``set_models``, recording the same full state) on the fluid and bare
  models: whether Batch is the faster path (both write into output arrays allocated once, as
  the sweep does);
- the sweep: ``comparisons.sweeps.run_sweep`` (everything included: building the models,
  initial states, controls, rollouts, faults check, measurements), rows in memory; and the same
  into a fresh output directory (CSV and heatmap too), as the command line runs it; and each
  sweep's own time, its wall less that of its ``mujoco.rollout`` call (the call timed by a
  wrapper), which is the gap between the sweep and the fluid rollout; and the sweep in memory
  with ``engine="batch"`` (its chunk stepped through ``mujoco.batch.Batch``, the same rows).

Target (issue 12): sweep / bare rollout >= 0.8. Then the Dask path: the same sweep on a
``dask.distributed.LocalCluster`` of 1 and of 2 worker processes (one rollout thread per chunk,
chunks of 10 points; workers warmed up first), alternating, if dask.distributed is installed.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
from mujoco import batch, rollout
from report import cores_available, machine_line, publish  # scripts/ is on sys.path

import hydro_plugin  # noqa: F401  (registers the plugin)
from comparisons import sweeps
from comparisons.sweeps import chunk
from mjcf import builder, fluid

GRID = {"omega": [float(w) for w in np.linspace(2.6, 4.0, 10)], "k": [30.0, 40.0, 50.0, 60.0]}
FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


class Rollouts:
    """The sweep's rollouts, prepared: fluid and bare models, initial states, controls."""

    def __init__(self, numerics: sweeps.Numerics, threads: int) -> None:
        pts = sorted(sweeps.points(grid=GRID), key=chunk.model_key)
        runs = [chunk._prepare(p, numerics) for p in pts]
        bare: dict[tuple, mujoco.MjModel] = {}
        for p in pts:
            spec = builder.build_spec(sweeps.line_hold_config(p, numerics))
            bare.setdefault(chunk.model_key(p), fluid.remove_fluid(spec).compile())
        self.models = {
            "fluid": [r.model for r in runs],
            "bare": [bare[chunk.model_key(r.point)] for r in runs],
        }
        sizes = {mujoco.mj_stateSize(m[0], FULL) for m in self.models.values()}
        assert len(sizes) == 1, "fluid and bare states differ in size"
        self.state0 = np.array([r.state0 for r in runs])
        self.ctrl = np.zeros((len(runs), numerics.nstep, self.models["fluid"][0].nu))
        for run, ctrl in zip(runs, self.ctrl, strict=True):
            run.control(0, numerics.nstep, ctrl)
        self.n = len(runs)
        nstate = mujoco.mj_stateSize(self.models["fluid"][0], FULL)
        self.out = {k: np.empty((self.n, self.ctrl.shape[1], nstate)) for k in self.models}
        self.datas = {
            k: [mujoco.MjData(m[0]) for _ in range(threads)] for k, m in self.models.items()
        }
        self.batches = {}
        for key, models in self.models.items():
            b = batch.Batch(models[0], self.n, nthread=threads)
            b.set_models(models)
            self.batches[key] = b

    def rollout(self, key: str) -> float:
        """Wall seconds of one mujoco.rollout call of all the rollouts, into the reused output
        array (as the sweep does: a fresh array of this size per call costs page faults)."""
        t0 = time.perf_counter()
        rollout.rollout(
            self.models[key], self.datas[key], self.state0, self.ctrl, state=self.out[key]
        )
        return time.perf_counter() - t0

    def batch(self, key: str) -> float:
        """Wall seconds of the same rollouts through Batch, recording the same full state."""
        t0 = time.perf_counter()
        self._batch(key)
        return time.perf_counter() - t0

    def _batch(self, key: str) -> np.ndarray:
        b, model = self.batches[key], self.models[key][0]
        nq, nv = model.nq, model.nv
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        b.qpos = self.state0[:, 1 : 1 + nq]
        b.qvel = self.state0[:, 1 + nq : 1 + nq + nv]
        out = {FULL: self.out[key]}
        return b.rollout(self.ctrl.shape[1], self.ctrl, record=(FULL,), out=out)[FULL]

    def check_batch(self) -> float:
        """Largest difference between Batch's and mujoco.rollout's states (fluid models)."""
        self.rollout("fluid")
        states = self.out["fluid"].copy()
        return float(np.abs(self._batch("fluid") - states).max())


#: Per local sweep (in memory: False, to disk: True), its wall seconds less those of its
#: mujoco.rollout calls: the sweep's own work (sweep_seconds appends).
OWN: dict[bool, list[float]] = {False: [], True: []}


def sweep_seconds(numerics: sweeps.Numerics, threads: int, to_disk: bool, **kwargs) -> float:
    """Wall seconds of one sweep of GRID; a local one's own seconds go to OWN."""
    calls: list[float] = []
    real = rollout.rollout

    def timed(*args, **kw):  # noqa: ANN002, ANN003, ANN202 (mujoco.rollout.rollout's)
        t0 = time.perf_counter()
        try:
            return real(*args, **kw)
        finally:
            calls.append(time.perf_counter() - t0)

    rollout.rollout = timed  # comparisons.sweeps.segments looks it up at each call
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "sweep" if to_disk else None
            t0 = time.perf_counter()
            result = sweeps.run_sweep(
                GRID, out, numerics=numerics, threads=threads, progress=False, **kwargs
            )
            wall = time.perf_counter() - t0
    finally:
        rollout.rollout = real
    assert len(result.rows) == len(sweeps.points(grid=GRID)) and not result.flagged
    if "executor" not in kwargs and kwargs.get("engine", "rollout") == "rollout":
        OWN[to_disk].append(wall - sum(calls))
    return wall


def interleave(
    paths: dict[str, Callable[[], float]], repeats: int, cpu: dict[str, list[float]] | None = None
) -> dict[str, list[float]]:
    """Wall seconds of each path per repeat, the paths alternating; `cpu` gets this process's
    CPU seconds (every thread's) of each run."""
    seconds: dict[str, list[float]] = {k: [] for k in paths}
    for _ in range(repeats):
        for key, run in paths.items():
            c0 = time.process_time()
            seconds[key].append(run())
            if cpu is not None:
                cpu.setdefault(key, []).append(time.process_time() - c0)
    return seconds


def local(numerics: sweeps.Numerics, threads: int, repeats: int) -> list[str]:
    r = Rollouts(numerics, threads)
    for key in r.models:  # warm up (numba's cached code, thread pools)
        r.rollout(key)
        r.batch(key)
    sweep_seconds(numerics, threads, False)
    OWN[False].clear()
    paths = {
        "bare mujoco.rollout": lambda: r.rollout("bare"),
        "fluid mujoco.rollout": lambda: r.rollout("fluid"),
        "bare Batch": lambda: r.batch("bare"),
        "fluid Batch": lambda: r.batch("fluid"),
        "sweep (run_sweep, rows in memory)": lambda: sweep_seconds(numerics, threads, False),
        "sweep, engine batch (rows in memory)": lambda: sweep_seconds(
            numerics, threads, False, engine="batch"
        ),
        "sweep to disk (CSV + heatmap)": lambda: sweep_seconds(numerics, threads, True),
    }
    cpu: dict[str, list[float]] = {}
    seconds = interleave(paths, repeats, cpu)
    limit, limit_cpu = seconds["bare mujoco.rollout"], cpu["bare mujoco.rollout"]
    rows = [
        f"{r.n} rollouts of {numerics.T:g} s ({numerics.nstep} Euler steps of "
        f"{numerics.timestep:g} s), {threads} threads; medians of {repeats} interleaved "
        "repeats; / bare: ratio of the medians, [range of the per-repeat ratios]; fastest: the "
        "fastest repeat of each; per CPU s: rollouts per CPU second of this process (all its "
        "threads; what other load on the machine changes least), median; cores used: CPU s over "
        "wall s, median (2 threads on an idle 2-core machine: 2)",
        "",
        "| path | rollouts/s | / bare mujoco.rollout | [range] | fastest / fastest bare | "
        "rollouts per CPU s | / bare (CPU) | cores used |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, runs in seconds.items():
        ratios = [b / s for b, s in zip(limit, runs, strict=True)]
        rows.append(
            f"| {key} | {r.n / statistics.median(runs):.1f} | "
            f"{statistics.median(limit) / statistics.median(runs):.2f} | "
            f"[{min(ratios):.2f}, {max(ratios):.2f}] | {min(limit) / min(runs):.2f} | "
            f"{r.n / statistics.median(cpu[key]):.1f} | "
            f"{statistics.median(limit_cpu) / statistics.median(cpu[key]):.2f} | "
            f"{statistics.median(c / w for c, w in zip(cpu[key], runs, strict=True)):.2f} |"
        )
    per = [
        a / b for a, b in zip(seconds["fluid mujoco.rollout"], seconds["fluid Batch"], strict=True)
    ]
    rows += [
        "",
        f"Batch over mujoco.rollout (fluid), per repeat: median {statistics.median(per):.2f}, "
        f"range [{min(per):.2f}, {max(per):.2f}]; their states agree to {r.check_batch():.1e}.",
    ]
    fluid = 1e3 * statistics.median(seconds["fluid mujoco.rollout"])
    own = {k: [1e3 * v for v in values] for k, values in OWN.items()}
    rows += [
        "",
        "The sweep's own time (its wall less that of its mujoco.rollout call: building and "
        "checking the models, initial states, controls, the faults check, measurements and rows; "
        f"to disk also the CSV and the heatmap), ms per sweep of {r.n} points, median [range]: in "
        f"memory {statistics.median(own[False]):.0f} [{min(own[False]):.0f}, "
        f"{max(own[False]):.0f}], to disk {statistics.median(own[True]):.0f} "
        f"[{min(own[True]):.0f}, {max(own[True]):.0f}]; the fluid rollout call alone: "
        f"{fluid:.0f} ms.",
    ]
    rows += stage_rows(r, repeats)
    return rows


STAGES = ("STEP", "POSITION", "VELOCITY", "ACTUATION", "ADVANCE")


def stage_rows(r: Rollouts, repeats: int, steps: int = 5000) -> list[str]:
    """Where a step's time goes: MuJoCo's own stage timers (``mjData.timer``) on the first
    model, bare and fluid, from the sweep's first initial state under its controls."""
    median: dict[str, dict[str, float]] = {}
    runs: dict[str, list[dict[str, float]]] = {"bare": [], "fluid": []}
    for _ in range(repeats):
        for key in runs:
            model = r.models[key][0]
            data = mujoco.MjData(model)
            mujoco.mj_setState(model, data, r.state0[0], FULL)
            data.ctrl[:] = r.ctrl[0, 0]
            mujoco.mj_step(model, data, 10)
            for timer in data.timer:
                timer.duration, timer.number = 0.0, 0
            mujoco.mj_step(model, data, steps)
            runs[key].append(
                {s: 1e6 * data.timer[int(getattr(mujoco.mjtTimer, f"mjTIMER_{s}"))].duration
                 / steps for s in STAGES}
            )  # fmt: skip
    for key, values in runs.items():
        median[key] = {s: statistics.median(v[s] for v in values) for s in STAGES}
    head = " | ".join(s.lower() for s in STAGES)
    cells = " | ".join(f"{median['bare'][s]:.2f} / {median['fluid'][s]:.2f}" for s in STAGES)
    return [
        "",
        f"MuJoCo's stage timers on one sweep model, us per mj_step (median of {repeats} runs of "
        f"{steps} steps), bare / fluid; the fluid plugin's compute runs in the velocity stage "
        "and computes the actuator forces itself (engine/actuation.py):",
        "",
        f"| {head} |",
        "|" + "---|" * len(STAGES),
        f"| {cells} |",
    ]


def dask_rows(numerics: sweeps.Numerics, repeats: int) -> list[str]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return ["", "dask.distributed is not installed in this environment: no Dask rows."]
    logging.getLogger("distributed").setLevel(logging.ERROR)
    clients = {}
    for workers in (1, 2):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
        clients[workers] = Client(cluster)
        warm = sweeps.points(grid={"omega": [3.2]})
        clients[workers].run(chunk.run_chunk, warm, sweeps.Numerics(T=2.0), 1)
    cores: dict[int, list[float]] = {w: [] for w in clients}

    def timed(w: int) -> float:
        """Wall seconds of one sweep on cluster `w`; its workers' CPU seconds / wall in cores."""
        c = clients[w]
        before = sum(c.run(time.process_time).values())
        wall = sweep_seconds(numerics, 1, False, executor=c, chunk_size=10)
        cores[w].append((sum(c.run(time.process_time).values()) - before) / wall)
        return wall

    try:
        seconds = interleave({w: (lambda w=w: timed(w)) for w in clients}, repeats)
    finally:
        for c in clients.values():
            cluster = c.cluster
            c.close()
            cluster.close()
    n = len(sweeps.points(grid=GRID))
    one = statistics.median(seconds[1])
    rows = [
        "",
        f"Dask: the same sweep (rows in memory) on a LocalCluster, worker processes of one thread, "
        f"one rollout thread per chunk, chunks of 10 points; medians of {repeats} interleaved "
        "repeats; cores used: the workers' CPU seconds over the wall time (what the machine's "
        "other load left them)",
        "",
        "| workers | rollouts/s | speed-up over 1 worker | [range] | cores used |",
        "|---|---|---|---|---|",
    ]
    for w, runs in seconds.items():
        ratios = [a / b for a, b in zip(seconds[1], runs, strict=True)]
        rows.append(
            f"| {w} | {n / statistics.median(runs):.1f} | {one / statistics.median(runs):.2f} | "
            f"[{min(ratios):.2f}, {max(ratios):.2f}] | {statistics.median(cores[w]):.2f} |"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--T", type=float, default=10.0, help="simulated seconds per point")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--omegas", type=int, default=10, help="omega values (x 4 k: points)")
    parser.add_argument("--no-dask", action="store_true", help="skip the LocalCluster rows")
    parser.add_argument("--out", type=Path, default=Path("results/bench_sweep_limit.md"))
    args = parser.parse_args()
    GRID["omega"] = [float(w) for w in np.linspace(2.6, 4.0, args.omegas)]
    numerics = sweeps.Numerics(T=args.T)
    rows = ["# Sweeps at the limit (scripts/bench_sweep_limit.py)", "", machine_line(load=True), ""]
    before = cores_available()
    rows += local(numerics, args.threads, args.repeats)
    print("\n".join(rows), flush=True)
    if not args.no_dask:
        rows += dask_rows(numerics, max(3, args.repeats // 2))
    rows += [
        "",
        "load average at the end " + " ".join(f"{v:.2f}" for v in os.getloadavg()),
        "",
        f"Cores the machine gave two concurrent busy processes (one: 1; an idle 2-core machine: "
        f"2), before / after the measurements: {before:.2f} / {cores_available():.2f}",
    ]
    publish(rows, args.out)


if __name__ == "__main__":
    main()
