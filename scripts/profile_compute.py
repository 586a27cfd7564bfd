"""Where one fluid evaluation's time goes: the plugin's compute, step by step, in nanoseconds.

    .venv/bin/python scripts/profile_compute.py [--model line] [--swarm 8] [--calls 200000]
        [--out FILE.md]

MuJoCo's stage timers see the plugin's ``compute`` only as part of the velocity stage. This
profile compiles a copy of ``hydro_plugin.engine.compute._evaluate`` (made from its source at
run time) with the CPU's cycle counter (``llvm.readcyclecounter``) read at the steps of its
docstring and between the statements below, runs it `--calls` times on one state of a shipped
model (or of the N-sphere swarm of scripts/bench_scale.py under Euler), and reports the mean
time of each part. The counter reads themselves cost about 12 ns each (a part that does nothing
shows that much), so the parts sum to more than the uninstrumented evaluation. The copy calls
the same compiled functions as the plugin. A missing anchor (the source of compute.py changed)
is an error, not a silent gap.
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

import mjcf
from hydro_plugin.engine import compute

#: (text, where the counter is read: "before" or "after" it, label of the part that ends
#: there), in source order.
ANCHORS = (
    ("    qpos = x.f64s(", "before", "integrator, sleep"),
    ("    geoms = carray(", "before", "qpos qvel nonfinite"),
    ("    # 1. centres, Jacobian, sphere velocities\n", "before", "sections"),
    ("    row = radius_changed(h, buf, radii)\n", "before", "P, radii"),
    ("    nefc = x.i32(", "before", "radius, free centre"),
    ("    c = x.section(buf, h, x.S_C, 3 * n)\n", "before", "sphere_space flag"),
    ("    # 2. kernel: A(P), g, and their generalized forms\n", "before", "dense jacobian"),
    ("    row = ballast(ma, da, buf, h, radii)\n", "before", "pair terms + overlap"),
    ("    plugin_share(", "before", "ballast check"),
    ("    fixed = not sphere_space", "before", "plugin_share"),
    ("    if sphere_space:\n        G_q[:] = 0.0", "before", "prepare (key)"),
    ("    # 3. every other smooth force\n", "before", "generalized_of"),
    ("    actuator = actuator_forces(m, d, buf, h)\n", "before", "callback, ctrl check"),
    ("    if _bias_is_zero(ma, h):", "before", "actuators"),
    ("    passive = x.f64s(", "before", "bias"),
    ("    xfrc_address = x.i64(", "before", "passive, applied, f"),
    ("    # 4. the integrator's matrix W", "before", "xfrc"),
    ("    if x.first_nonfinite(tau) >= 0:", "before", "W and the coupled solve"),
    ("    # snapshot of the inputs", "before", "fluid force out"),
    ("    save_state(m, d, buf, h)\n", "before", "snapshot of inputs"),
    ("    h[I.H_SNAP] = SNAP_TAKEN\n", "after", "snapshot of state"),
)  # fmt: skip

COUNTER = '''
from llvmlite import ir as _ir
from numba.extending import intrinsic as _intrinsic


@_intrinsic
def _cycles(typingctx):
    def codegen(context, builder, signature, args):
        fnty = _ir.FunctionType(_ir.IntType(64), [])
        fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=fnty)
        return builder.call(fn, [])

    return types.int64(), codegen


@njit
def _tick(ticks, k):
    now = _cycles()
    ticks[k] += now - ticks[-1]
    ticks[-1] = now
'''


def instrumented_source() -> str:
    """compute.py's imports and _evaluate, renamed _profiled, with a counter read at each
    anchor (the part that ends there is its index) and at entry."""
    source = inspect.getsource(compute)
    first_helper = source.rindex("\n@", 0, source.index("def _bias_is_zero")) + 1  # its decorator
    head = source[:first_helper]
    start = source.index("@njit(**x.JIT)\ndef _evaluate(")
    body = source[start : source.index("@cfunc(", start)]
    body = body.replace("def _evaluate(m, d, buf):", "def _profiled(m, d, buf, ticks):", 1)
    position = 0
    for k, (anchor, where, _) in enumerate(ANCHORS):
        at = body.find(anchor, position)
        if at < 0:
            raise SystemExit(f"profile_compute: {anchor.strip()!r} is not in compute.py")
        indent = anchor[: len(anchor) - len(anchor.lstrip())]
        insert = f"{indent}_tick(ticks, {k})\n"
        at = at if where == "before" else at + len(anchor)
        body = body[:at] + insert + body[at:]
        position = at + len(insert) + (len(anchor) if where == "before" else 0)
    body = body.replace("@njit(**x.JIT)", "@njit", 1)
    helpers = source[first_helper:start]
    helpers = helpers.replace("@njit(**x.JIT)", "@njit").replace(
        "@inline\n", '@njit(inline="always")\n'
    )
    return head + COUNTER + helpers + body


def load_profiled():
    """The instrumented module, compiled (not cached) from a temporary file."""
    folder = Path(tempfile.mkdtemp(prefix="profile_compute_"))
    path = folder / "profiled_compute.py"
    path.write_text(instrumented_source())
    spec = importlib.util.spec_from_file_location("profiled_compute", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["profiled_compute"] = module
    spec.loader.exec_module(module)
    return module


def _model(name: str) -> mujoco.MjModel:
    """A shipped model, or "swarmN": the N free spheres of scripts/bench_scale.py, Euler."""
    if not name.startswith("swarm"):
        return mujoco.MjModel.from_xml_path(str(mjcf.path(name)))
    from mjcf.swarm import swarm_spec

    spec = swarm_spec(int(name.removeprefix("swarm")))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    return spec.compile()


def profile(model_name: str, calls: int) -> list[str]:
    from numba import carray, njit

    from hydro_plugin.engine import access as x
    from hydro_plugin.engine import capi
    from hydro_plugin.engine import instance as I

    module = load_profiled()
    profiled, cycles = module._profiled, module._cycles

    @njit
    def run(m, d, count, ticks):
        buf = x.buffer(d, 0)
        h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
        da = capi.address_of(d)
        nv = h[I.H_NV]
        for _ in range(count):
            ticks[-1] = cycles()
            profiled(m, d, buf, ticks)
            for a in range(nv):  # compute adds to these: keep them from growing
                x.f64s(x.i64(da + h[x.D_PASSIVE]), nv)[a] = 0.0
                x.f64s(x.i64(da + h[x.D_FLUID]), nv)[a] = 0.0

    @njit
    def plain(m, d, count):  # the same loop around the plugin's own, uninstrumented _evaluate
        buf = x.buffer(d, 0)
        h = carray(capi.voidptr(buf), I.H_SIZE, np.int64)
        da = capi.address_of(d)
        nv = h[I.H_NV]
        for _ in range(count):
            compute._evaluate(m, d, buf)
            for a in range(nv):
                x.f64s(x.i64(da + h[x.D_PASSIVE]), nv)[a] = 0.0
                x.f64s(x.i64(da + h[x.D_FLUID]), nv)[a] = 0.0

    model = _model(model_name)
    data = mujoco.MjData(model)
    data.qvel[:] = np.linspace(-0.4, 0.5, model.nv)
    data.ctrl[:] = 0.2
    mujoco.mj_step(model, data, 100)
    ticks = np.zeros(len(ANCHORS) + 1, dtype=np.int64)
    run(model._address, data._address, 10, ticks)
    best = None
    for _ in range(3):
        ticks[:] = 0
        t0 = time.perf_counter()
        run(model._address, data._address, calls, ticks)
        seconds = time.perf_counter() - t0
        if best is None or seconds < best[0]:
            best = (seconds, ticks[:-1].copy())
    seconds, parts = best
    plain(model._address, data._address, 10)
    uninstrumented = min(_timed(plain, model, data, calls) for _ in range(3))
    per_tick = seconds / parts.sum()  # seconds per counter unit, from the wall clock
    rows = [
        f"## {model_name} (nv = {model.nv}): one instrumented evaluation "
        f"{1e9 * seconds / calls:.0f} ns, uninstrumented {1e9 * uninstrumented / calls:.0f} ns "
        f"(best of 3 x {calls} calls)",
        "",
        "| part of compute | ns |",
        "|---|---|",
    ]
    rows += [
        f"| {label} | {1e9 * per_tick * parts[k] / calls:.0f} |"
        for k, (_, _, label) in enumerate(ANCHORS)
    ]
    return rows


def _timed(loop, model: mujoco.MjModel, data: mujoco.MjData, calls: int) -> float:
    t0 = time.perf_counter()
    loop(model._address, data._address, calls)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", action="append", choices=mjcf.MODEL_NAMES)
    parser.add_argument("--swarm", type=int, action="append", default=[], metavar="N",
                        help="also profile the N-sphere swarm of bench_scale.py (Euler)")
    parser.add_argument("--calls", type=int, default=200_000)
    parser.add_argument("--out", type=Path, default=Path("results/profile_compute.md"))
    args = parser.parse_args()
    rows = ["# Where a fluid evaluation's time goes (scripts/profile_compute.py)", "",
            machine_line(), ""]  # fmt: skip
    names = args.model or ([] if args.swarm else ["line", "planar"])
    for name in [*names, *(f"swarm{n}" for n in args.swarm)]:
        rows += profile(name, args.calls) + [""]
    publish(rows, args.out)


if __name__ == "__main__":
    main()
