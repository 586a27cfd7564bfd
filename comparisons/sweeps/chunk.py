"""Running one chunk of grid points: one ``mujoco.rollout`` call, one row per point.

Grid points are sorted by model (one compiled MjModel per distinct ``k, damping, mu1, mu2, d0``;
``omega`` and ``amplitude`` only change the control sequence) and cut into chunks. A chunk is one
call of ``mujoco.rollout.rollout`` (MuJoCo's C loop, ``threads`` threads, one model per
trajectory); the fluid is each model's engine plugin, which runs without the GIL. The servo
control is the feed-forward ``servo_ctrl(xi, xi')`` of :func:`mjcf.builder.servo_ctrl` sampled at
each step's start time, which is exactly what :func:`comparisons.mujoco_rollout.rollout` applies
with Euler (its control callback runs once per step at the step's time). With RK4 the control is
held over the step (the project's rollout evaluates it at every stage) and sampled at the step's
midpoint.

:func:`run_chunk` is the unit of work sent to an executor: a module-level function of its
arguments only (it pickles by reference). Models are built in the process that runs it and kept
in a small per-process cache; one chunk runs at a time per process (a lock), so each worker
process gives its ``threads`` cores to MuJoCo.
"""

from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

import hydro_plugin
from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import initial_state, servo_for_joint
from comparisons.sweeps.grid import Numerics, line_hold_config, model_key, parameters
from comparisons.sweeps.measure import band, measure
from mjcf import builder

#: Models kept per process between chunks.
_MODEL_CACHE_SIZE = 32
_LOCK = threading.Lock()
_MODELS: OrderedDict[tuple, mujoco.MjModel] = OrderedDict()


def _model(point: Mapping[str, float], numerics: Numerics) -> mujoco.MjModel:
    """The model of `point` (built once per process, kept in a small cache)."""
    key = (*model_key(point), numerics.timestep, numerics.integrator)
    if key in _MODELS:
        _MODELS.move_to_end(key)
        return _MODELS[key]
    model = builder.build_model(line_hold_config(point, numerics))
    hydro_plugin.check(model)  # the fluid is the model's engine plugin
    _MODELS[key] = model
    while len(_MODELS) > _MODEL_CACHE_SIZE:
        _MODELS.popitem(last=False)
    return model


def clear_models() -> None:
    """Forget the models this process built for sweeps."""
    with _LOCK:
        _MODELS.clear()


def run_chunk(
    chunk: Sequence[Mapping[str, float]],
    numerics: Numerics = Numerics(),  # noqa: B008 (frozen)
    threads: int | None = None,
    scenario: str = "line_hold",
) -> list[dict[str, object]]:
    """Simulate the points of `chunk` together (one ``mujoco.rollout`` call); their rows.

    This is the unit of work of a sweep and the task sent to an executor: it needs nothing but
    its arguments (models are built in the process that runs it).
    """
    from mujoco import rollout as mj_rollout

    parameters(scenario)
    if not chunk:
        return []
    threads = max(1, int(threads or os.cpu_count() or 1))
    with _LOCK:
        start = time.perf_counter()
        nstep = numerics.nstep
        h = numerics.timestep
        # control held over each step: sampled at its start (Euler, as the project's rollout
        # does) or at its midpoint (RK4, the hold's second-order choice)
        t = h * (np.arange(nstep) + (0.5 if numerics.integrator == "rk4" else 0.0))
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        models, initial, control = [], [], []
        for point in chunk:
            model = _model(point, numerics)
            data = mujoco.MjData(model)
            inp = Sinusoid(float(point["amplitude"]), float(point["omega"]))
            initial_state(model, data, {"xi1": inp})
            state = np.empty(mujoco.mj_stateSize(model, spec))
            mujoco.mj_getState(model, data, state, spec)
            actuator = servo_for_joint(model, "xi1")
            kp = model.actuator_gainprm[actuator, 0]
            kv = -model.actuator_biasprm[actuator, 2]
            phase = inp.omega * t
            xi = inp.amplitude * np.cos(phase)
            xi_dot = -inp.amplitude * inp.omega * np.sin(phase)
            ctrl = np.zeros((nstep, model.nu))
            ctrl[:, actuator] = xi + kv / kp * xi_dot  # mjcf.builder.servo_ctrl, vectorised
            models.append(model)
            initial.append(state)
            control.append(ctrl)
        datas = [mujoco.MjData(models[0]) for _ in range(min(threads, len(chunk)))]
        states, _ = mj_rollout.rollout(models, datas, np.array(initial), np.array(control))
        rows = []
        for point, model, state0, traj in zip(chunk, models, initial, states, strict=True):
            # state = (time, qpos, qvel); states[j] is the state after step j + 1
            qpos = np.vstack([state0[1 : 1 + model.nq], traj[:, 1 : 1 + model.nq]])
            x1 = qpos[:, model.joint("x1").qposadr[0]]
            x2 = qpos[:, model.joint("x2").qposadr[0]]
            xi2 = qpos[:, model.joint("xi2").qposadr[0]]
            radii = sum(float(model.geom(f"shell{i}").size[0]) for i in (1, 2))
            config = line_hold_config(point, numerics)
            lo, hi = band(config, float(point["damping"]))
            row: dict[str, object] = {n: float(point[n]) for n in parameters(scenario)}
            row.update(T=numerics.T, timestep=h, integrator=numerics.integrator)
            row.update(measure(x2 - x1, xi2, h, float(point["omega"]), radii))
            row.update(band_lo=lo, band_hi=hi)
            rows.append(row)
        wall = (time.perf_counter() - start) / len(chunk)
    for row in rows:
        row["wall_s"] = wall
    return rows
