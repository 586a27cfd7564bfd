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
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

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


def profile(n: int, reps: int) -> dict[str, float]:
    """Microseconds per call of the parts of one fluid evaluation (Euler) of the N-sphere swarm,
    timed inside compiled loops on the instance buffer of a live mjData: the pair terms (A and
    g), the per-tree blocks (W factorized, S = J W^-1 J^T), and the solves of the sphere
    system: the preconditioner and GMRES, the direct LU of I + A S, and the inertia form (the
    one the plugin takes for these free spheres up to 3N = sphere_system.INERTIA_FORM_MAX)."""
    import ctypes

    from numba import njit

    from hydro_plugin.engine import access as x
    from hydro_plugin.engine import capi
    from hydro_plugin.engine import instance as I
    from hydro_plugin.engine import sphere_space as sp
    from hydro_plugin.engine import sphere_system as system
    from hydro_plugin.kernel import PAPER, pair_terms

    spec = swarm_spec(n)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qvel[:] = np.linspace(-0.1, 0.1, model.nv)
    data.ctrl[:] = 0.3
    mujoco.mj_step(model, data, 10)
    buf = int(data.plugin_data[0])
    h = np.ctypeslib.as_array((ctypes.c_int64 * I.H_SIZE).from_address(buf))

    def section(name: str, size: int) -> np.ndarray:
        address = int(buf + 8 * h[I.S[name]])
        return np.ctypeslib.as_array((ctypes.c_double * size).from_address(address))

    m3 = 3 * n
    P, V, radii = section("P", m3).copy(), section("V", m3).copy(), section("radii", n).copy()
    A, g = np.zeros((m3, m3)), np.zeros(m3)
    rhs, u = section("rhs", model.nv), section("u", m3)
    b, y = np.zeros(m3), np.zeros(m3)

    @njit
    def pairs(reps, radii, P, V, A, g):
        for _ in range(reps):
            pair_terms(1.0, PAPER, radii, P, V, A, g, np.zeros(0))

    @njit
    def blocks(reps, m, d, buf, h, rhs, u):
        for _ in range(reps):
            sp._tree_blocks(capi.voidptr(m), capi.voidptr(d), buf, h, x.EULER, rhs, u)

    @njit
    def precondition(reps, buf, h, A):
        for _ in range(reps):
            system._preconditioner(buf, h, A)

    @njit
    def solve(reps, buf, h, A, b, y):
        for _ in range(reps):
            system._gmres(buf, h, A, b, y)

    @njit
    def direct(reps, buf, h, A, b, y):
        for _ in range(reps):
            system._direct(buf, h, A, b, y)

    @njit
    def inertia(reps, buf, h, A, u, b, y):
        for _ in range(reps):
            system.solve_inertia_form(buf, h, A, u, b, y)

    pairs(1, radii, P, V, A, g)
    A -= np.diag(np.repeat(section("ballast", n), 3))  # the plugin's share, as compute forms it
    blocks(1, model._address, data._address, buf, h, rhs, u)
    system.dense_product(A, u, b)
    steps = {}
    for name, call in (
        ("pair terms", lambda k: pairs(k, radii, P, V, A.copy(), g)),
        ("tree blocks", lambda k: blocks(k, model._address, data._address, buf, h, rhs, u)),
        ("preconditioner", lambda k: precondition(k, buf, h, A)),
        ("GMRES", lambda k: solve(k, buf, h, A, b, y)),
        ("direct LU", lambda k: direct(k, buf, h, A, b, y)),
        ("inertia form", lambda k: inertia(k, buf, h, A, u.copy(), b, y)),
    ):
        call(1)
        runs = []
        for _ in range(3):  # the fastest of three: the parts are timed one after another
            t0 = time.perf_counter()
            call(reps)
            runs.append(1e6 * (time.perf_counter() - t0) / reps)
        steps[name] = min(runs)
    return steps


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
    parts = {n: profile(n, 10000 if n <= 8 else 150) for n in (8, 64) if n in args.counts}
    lines = [
        "# Sphere-count scaling of the fluid plugin (scripts/bench_scale.py)", "",
        machine_line(), "",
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
    if parts:
        lines += ["", "Profile of one fluid evaluation (Euler), us per call of each part "
                  "(fastest of three):", ""]  # fmt: skip
        lines += ["| part | " + " | ".join(f"N = {n}" for n in parts) + " |",
                  "|---|" + "---|" * len(parts)]  # fmt: skip
        for name in next(iter(parts.values())):
            cells = " | ".join(f"{p[name]:.1f}" for p in parts.values())
            lines.append(f"| {name} | {cells} |")
        from hydro_plugin.engine.sphere_system import INERTIA_FORM_MAX

        taken = ", ".join(
            f"N = {n}: {'inertia form' if 3 * n <= INERTIA_FORM_MAX else 'preconditioner + GMRES'}"
            for n in parts
        )
        lines += ["", f"The plugin's solve of the sphere system: {taken}."]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
