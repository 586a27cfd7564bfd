"""MuJoCo with the fluid plugin against the scipy reference, at equal accuracy, on Fig. 2 (60 s).

    PYTHONPATH=. .venv/bin/python scripts/bench_reference.py [--repeats 3] [--t-end 60]

Every run is scored against the reference's own tight solution (``reference.integrate`` at
rtol 1e-12, atol 1e-14, on the same sample times, every 0.005 s): the maximum sphere-centre
error over the run must be <= 2e-4 (the project's Fig. 2 tolerance) for its time to count.
MuJoCo positions are the joint positions ``qpos`` at the sample time (sphere joints carry
``ref``, so ``qpos`` is the world coordinate); ``comparisons.mujoco_rollout.Rollout.centres``
is ``data.xpos``, computed at the *start* of the last step, one step behind ``qpos``, and its
error is printed alongside for the project rollout.

MuJoCo configurations (model compilation excluded from the times; the fluid is the models'
engine plugin):

- ``project rollout``: :func:`comparisons.mujoco_rollout.rollout` (Python loop over ``mj_step``,
  servo set by a Python control callback), the default Euler model (h = 5e-4); and RK4.
- ``C rollout``: ``mujoco.rollout.rollout`` on one thread with the servo control precomputed per
  step (what :mod:`comparisons.sweeps` does), Euler at several steps.

The servo is the default 500 rad/s at h <= 5e-4 and softer, ``servo_omega = 0.25 / h``, at the
coarser steps: at 500 rad/s they are past the servo's stability (``omega h`` at most 0.74 for
Euler, 1.82 for RK4, :func:`mjcf.config.max_servo_omega_h`). A softer servo lags its input more
(about ``|xi''| / omega^2``), which is part of the error scored here.

Reference configurations (the lambdified equations are derived once before timing):

- ``reference.integrate`` at rtol 1e-10 (the loosest it accepts), atol 1e-12.
- ``solve_ivp`` DOP853 called directly on the reference's right-hand side
  (``reference.Equations(system).rhs``, from ``reference.initial_state``) at looser tolerances, to
  find its cheapest setting that still meets the accuracy.

Times are the best of ``--repeats`` runs (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

import hydro_plugin  # noqa: F401  (registers the fluid plugin)
from comparisons import reference
from comparisons.mujoco_rollout import initial_state, rollout, servo_for_joint
from comparisons.paper_inputs import fig2_inputs
from comparisons.systems import reference_positions, reference_system
from mjcf import builder

SAMPLE_DT = 0.005
TOLERANCE = 2e-4


def servo_omega(h: float) -> float:
    """The servo of a run at step h: the default, or 0.25 / h where that is softer."""
    return min(builder.DEFAULT_SERVO_OMEGA, 0.25 / h)


def best_of(repeats: int, fn):  # noqa: ANN001, ANN201
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def mujoco_project(config: builder.SystemConfig, t_end: float, repeats: int):  # noqa: ANN201
    model = builder.build_model(config)
    every = int(round(SAMPLE_DT / config.timestep))
    inputs = fig2_inputs()

    def run():  # noqa: ANN202
        return rollout(model, inputs, t_end, sample_every=every)

    wall, run_ = best_of(repeats, run)
    x = np.stack([run_.joint("x1"), run_.joint("x2")], axis=1)
    return wall, x, run_.centres[:, :, 0]


def mujoco_c(config: builder.SystemConfig, t_end: float, repeats: int):  # noqa: ANN201
    from mujoco import rollout as mj_rollout

    model = builder.build_model(config)
    h = config.timestep
    every = int(round(SAMPLE_DT / h))
    nstep = int(round(t_end / h))
    inputs = fig2_inputs()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    data = mujoco.MjData(model)
    x1 = model.joint("x1").qposadr[0]
    x2 = model.joint("x2").qposadr[0]
    # the first call also starts the thread pool: warm up outside the timing
    initial_state(model, data, inputs)
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    mj_rollout.rollout(model, [data], state[None], np.zeros((1, 10, model.nu)))

    def run():  # noqa: ANN202
        initial_state(model, data, inputs)
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        t = h * np.arange(nstep)
        control = np.zeros((1, nstep, model.nu))
        for joint, inp in inputs.items():
            a = servo_for_joint(model, joint)
            kp, kv = builder.servo_gains(model, a)
            kv_over_kp = kv / kp
            phase = inp.omega * t + inp.phase
            control[0, :, a] = inp.offset + inp.amplitude * (
                np.cos(phase) - kv_over_kp * inp.omega * np.sin(phase)
            )
        states, _ = mj_rollout.rollout(model, [data], state[None], control)
        traj = states[0, every - 1 :: every, 1 : 1 + model.nq]  # after steps every, 2 every..
        q = np.vstack([state[1 : 1 + model.nq], traj])
        return np.stack([q[:, x1], q[:, x2]], axis=1)

    wall, x = best_of(repeats, run)
    return wall, x


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    t_end, repeats = args.t_end, args.repeats
    config = builder.line()
    system = reference_system(config, fig2_inputs())
    p0 = reference_positions(config)
    t = np.linspace(0.0, t_end, int(round(t_end / SAMPLE_DT)) + 1)
    print(
        f"Fig. 2, t in [0, {t_end:g}], samples every {SAMPLE_DT} s; accuracy: max sphere-centre "
        f"error vs reference.integrate(rtol=1e-12) <= {TOLERANCE:g}; best of {repeats}; "
        f"{os.cpu_count()} CPUs, load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())
    )
    start = time.perf_counter()
    reference.integrate(system, t[:3], p0=p0)  # derive and lambdify outside the timings
    print(
        f"reference set-up (sympy derivation, lambdify; once per process): "
        f"{time.perf_counter() - start:.2f} s"
    )
    start = time.perf_counter()
    tight = reference.integrate(system, t, p0=p0, rtol=1e-12, atol=1e-14)
    print(f"tight reference: {time.perf_counter() - start:.2f} s")
    truth = tight.p[:, :, 0]

    rows = []

    def record(name: str, wall: float, x: np.ndarray, note: str = "") -> None:
        error = float(np.abs(x - truth).max())
        rows.append((name, wall, error, note))
        verdict = "ok" if error <= TOLERANCE else "NOT ok"
        print(f"  {name:50s} {wall:8.3f} s  error {error:.2e}  {verdict} {note}", flush=True)

    print("MuJoCo + fluid plugin:")
    wall, x, centres = mujoco_project(config, t_end, repeats)
    lag = float(np.abs(centres - truth).max())
    record("project rollout, Euler h=5e-4 (default)", wall, x, f"(Rollout.centres: {lag:.2e})")
    for h in (1e-3, 2.5e-3, 5e-3):  # steps that divide the sample interval
        line = builder.line(integrator="rk4", timestep=h, servo_omega=servo_omega(h))
        wall, x, _ = mujoco_project(line, t_end, repeats)
        record(f"project rollout, RK4 h={h:g} (servo {line.servo_omega:g} rad/s)", wall, x)
    for h in (5e-4, 1e-3, 2.5e-3, 5e-3):
        line = builder.line(timestep=h, servo_omega=servo_omega(h))
        wall, x = mujoco_c(line, t_end, repeats)
        record(f"C rollout (1 thread), Euler h={h:g} (servo {line.servo_omega:g} rad/s)", wall, x)

    print("reference (scipy DOP853 on the lambdified equations):")
    wall, sol = best_of(repeats, lambda: reference.integrate(system, t, p0=p0))
    record("reference.integrate rtol=1e-10 (its loosest)", wall, sol.p[:, :, 0])
    model = reference.Equations(system)  # the reference's own right-hand side
    y0 = reference.initial_state(system, p0)
    for rtol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9):

        def direct(rtol=rtol):  # noqa: ANN202
            return solve_ivp(
                model.rhs, (t[0], t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol, atol=rtol * 1e-2
            )

        wall, res = best_of(repeats, direct)
        record(f"solve_ivp DOP853 on reference rhs, rtol={rtol:g}", wall, res.y[:2].T)

    ok = [(name, wall) for name, wall, error, _ in rows if error <= TOLERANCE]
    mj = [(n, w) for n, w in ok if not n.startswith(("reference", "solve_ivp"))]
    ref = [(n, w) for n, w in ok if n.startswith(("reference", "solve_ivp"))]
    default = next(w for n, w, _, _ in rows if n.startswith("project rollout, Euler"))
    ref_default = next(w for n, w, _, _ in rows if n.startswith("reference.integrate"))
    print("\nratios (reference time / MuJoCo time; > 1: MuJoCo faster):")
    ratio = ref_default / default
    print(f"  project rollout, default Euler, vs reference.integrate(1e-10): {ratio:.3g}")
    if mj and ref:
        fast_mj = min(mj, key=lambda r: r[1])
        fast_ref = min(ref, key=lambda r: r[1])
        print(
            f"  fastest accurate MuJoCo ({fast_mj[0]}, {fast_mj[1]:.3f} s) vs fastest accurate "
            f"reference ({fast_ref[0]}, {fast_ref[1]:.3f} s): {fast_ref[1] / fast_mj[1]:.3g}"
        )
        print(
            f"  fastest accurate MuJoCo vs reference.integrate(1e-10): "
            f"{ref_default / fast_mj[1]:.3g}"
        )


if __name__ == "__main__":
    main()
