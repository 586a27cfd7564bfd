"""Cost of the fluid plugin per mj_step: bare MuJoCo, the Python callback, the compiled one.

    PYTHONPATH=. .venv/bin/python scripts/bench_step.py [--steps 2000] [--repeats 7]

For each model the three variants are timed side by side in one run (interleaved, fresh state
each repeat; the median of the repeats is reported, in microseconds per step) with their ratio to
the bare step. Then a threaded ``mujoco.rollout`` with the compiled callback on 1 and 2 threads
(and bare MuJoCo for comparison): the compiled callback runs in parallel (the speed-up needs two
free cores; on a loaded machine compare with bare MuJoCo's). Last, a load-independent check: a
rollout running in another thread finishes while this thread holds the GIL (a busy Python loop
with a long switch interval) only if the callback never takes the GIL. Needs numba (the ``fast``
extra).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time

import mujoco
import numpy as np

import hydro_plugin
import mjcf
from mjcf import builder

VARIANTS = ("bare", "python", "compiled")


def three_spheres() -> mujoco.MjModel:
    rho = 1.3
    config = builder.planar(rho=rho, R=(2.0, 1.5), positions=((-4.0, 0.0), (4.0, 1.0)))
    spec = builder.build_spec(config)
    builder.add_fluid_sphere(spec, "sphere3", R=1.0, position=(0.0, 7.0), m=5.0)
    with hydro_plugin.suspended():
        return spec.compile()


def bench_models() -> dict[str, mujoco.MjModel]:
    out = {name: mjcf.load(name) for name in mjcf.MODEL_NAMES}
    out["line_compliant (RK4)"] = builder.build_model(builder.line_compliant(integrator="rk4"))
    out["three_spheres"] = three_spheres()
    return out


def start(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_resetData(model, data)
    data.qvel[:] = np.linspace(-0.4, 0.5, model.nv)
    data.ctrl[:] = 0.2


def time_steps(model: mujoco.MjModel, data: mujoco.MjData, variant: str, steps: int) -> float:
    """Microseconds per mj_step with `variant` installed."""
    start(model, data)
    plugin = None if variant == "bare" else hydro_plugin.install(model, implementation=variant)
    try:
        mujoco.mj_step(model, data)  # warm up
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        elapsed = time.perf_counter() - t0
    finally:
        if plugin is not None:
            plugin.uninstall()
    return 1e6 * elapsed / steps


def bench_step(steps: int, repeats: int) -> None:
    print(
        f"us per mj_step, median of {repeats} x {steps} steps (python: {steps // 10});\n"
        f"ratio = variant / bare; (fastest): the same from the fastest repeats\n"
    )
    header = (
        f"{'model':22s} {'nv':>3s} {'bare':>7s} {'python':>8s} {'compiled':>9s} "
        f"{'py/bare':>8s} {'comp/bare':>10s} {'(fastest)':>10s}"
    )
    print(header)
    print("-" * len(header))
    for name, model in bench_models().items():
        data = mujoco.MjData(model)
        times: dict[str, list[float]] = {v: [] for v in VARIANTS}
        for _ in range(repeats):
            for variant in VARIANTS:
                n = steps if variant != "python" else max(steps // 10, 50)
                times[variant].append(time_steps(model, data, variant, n))
        med = {v: statistics.median(t) for v, t in times.items()}
        best = {v: min(t) for v, t in times.items()}
        print(
            f"{name:22s} {model.nv:3d} {med['bare']:7.2f} {med['python']:8.1f} "
            f"{med['compiled']:9.2f} {med['python'] / med['bare']:8.1f} "
            f"{med['compiled'] / med['bare']:10.2f} {best['compiled'] / best['bare']:10.2f}"
        )


def rollout_batch(nbatch: int) -> tuple[mujoco.MjModel, np.ndarray]:
    """The damped line_compliant model and `nbatch` copies of its started full physics state."""
    model = builder.build_model(builder.line_compliant(damping=0.7))
    data = mujoco.MjData(model)
    start(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return model, np.tile(state, (nbatch, 1))


def bench_rollout(nbatch: int, nstep: int, repeats: int) -> None:
    try:
        from mujoco import rollout
    except ImportError:
        print("\nmujoco.rollout is not available: no threaded rollout timing")
        return
    model, initial = rollout_batch(nbatch)
    control = np.full((nbatch, nstep, model.nu), 0.2)
    print(
        f"\nthreaded mujoco.rollout, line_compliant, {nbatch} rollouts x {nstep} steps "
        f"(median of {repeats}; {os.cpu_count()} CPUs visible)\n"
    )
    header = (
        f"{'variant':10s} {'1 thread s':>11s} {'2 threads s':>12s} {'speed-up':>9s} "
        f"{'(fastest)':>10s}"
    )
    print(header)
    print("-" * len(header))
    for variant in ("bare", "compiled"):
        plugin = None if variant == "bare" else hydro_plugin.install(model, variant)
        try:
            result, fastest = {}, {}
            for nthread in (1, 2):
                datas = [mujoco.MjData(model) for _ in range(nthread)]
                rollout.rollout(model, datas, initial[:1], control[:1, :10])  # warm up the pool
                runs = []
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    rollout.rollout(model, datas, initial, control)
                    runs.append(time.perf_counter() - t0)
                result[nthread], fastest[nthread] = statistics.median(runs), min(runs)
        finally:
            if plugin is not None:
                plugin.uninstall()
        print(
            f"{variant:10s} {result[1]:11.3f} {result[2]:12.3f} {result[1] / result[2]:9.2f} "
            f"{fastest[1] / fastest[2]:10.2f}"
        )


def rollout_without_gil(variant: str, wait: float = 3.0) -> str:
    """Whether a 2-thread rollout in a worker thread finishes while this thread holds the GIL
    (busy in Python, with a long switch interval, for at most `wait` seconds)."""
    from mujoco import rollout

    nbatch, nstep = 4, 50000 if variant == "compiled" else 1000
    model, initial = rollout_batch(nbatch)
    control = np.full((nbatch, nstep, model.nu), 0.2)
    out = np.full((nbatch, nstep, initial.shape[1]), np.nan)
    datas = [mujoco.MjData(model) for _ in range(2)]
    with hydro_plugin.installed(model, variant):
        worker = threading.Thread(
            target=rollout.rollout, args=(model, datas, initial, control), kwargs={"state": out}
        )
        worker.start()
        while np.isnan(out[0, 0, 0]) and worker.is_alive():  # until the rollout runs
            time.sleep(1e-4)
        interval = sys.getswitchinterval()
        sys.setswitchinterval(10 * wait)
        try:
            done_before = not np.isnan(out[:, -1]).any()
            t0, finished = time.perf_counter(), False
            while time.perf_counter() - t0 < wait:  # busy in Python: this thread keeps the GIL
                if not np.isnan(out[:, -1]).any():
                    finished = True
                    break
            elapsed = time.perf_counter() - t0
        finally:
            sys.setswitchinterval(interval)
        worker.join()
    if done_before:
        return f"inconclusive: {nbatch} x {nstep} steps were done before the check began"
    if finished:
        return f"{nbatch} x {nstep} steps finished {elapsed:.2f} s into the hold"
    return f"{nbatch} x {nstep} steps not finished after {elapsed:.2f} s (waits for the GIL)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per timing")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (median)")
    parser.add_argument("--rollout-batch", type=int, default=8)
    parser.add_argument("--rollout-steps", type=int, default=5000)
    args = parser.parse_args()
    t0 = time.perf_counter()
    from hydro_plugin import compiled  # noqa: F401  (numba compiles or loads its cache here)

    print(f"import hydro_plugin.compiled: {time.perf_counter() - t0:.2f} s\n")
    bench_step(args.steps, args.repeats)
    bench_rollout(args.rollout_batch, args.rollout_steps, max(3, args.repeats // 2))
    print("\n2-thread rollout in a worker thread while the main thread holds the GIL:")
    for variant in ("compiled", "python"):
        print(f"  {variant:9s} {rollout_without_gil(variant)}")


if __name__ == "__main__":
    main()
