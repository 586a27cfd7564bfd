"""Running one chunk of grid points: their runs rolled out together, one row per point.

Grid points are sorted by model (one compiled MjModel per distinct ``k, damping, mu1, mu2, d0``;
``omega`` and ``amplitude`` only change the control sequence; the ``mjcf`` scenario has one model,
its file's, :mod:`.source`) and cut into chunks. A chunk's runs advance together through
``mujoco.rollout.rollout`` (MuJoCo's C loop, ``threads`` threads, one model per trajectory), one
call per segment of steps (:mod:`.segments`: the states a chunk holds do not grow with ``T``);
the fluid is each model's engine plugin, which runs without the GIL. The servo control is the
feed-forward ``servo_ctrl(xi, xi')`` of :func:`mjcf.builder.servo_ctrl` sampled at each step's
start time, which is exactly what :func:`comparisons.mujoco_rollout.rollout` applies with Euler
(its control callback runs once per step at the step's time). With RK4 the control is held over
the step (the project's rollout evaluates it at every stage) and sampled at the step's midpoint.

:func:`run_chunk` is the unit of work sent to an executor: a module-level function of its arguments
only (it pickles by reference). Models are built in the process that runs it and kept in a small
per-process cache; one chunk runs at a time per process (a lock), so each worker process gives its
``threads`` cores to MuJoCo. Within a chunk the models share one scratch MjData (one rollout call
needs one size signature; the fluid plugin's set-up of an MjData costs ~1-4 ms), which the rollout
then uses as a thread's, and each distinct start (model, the drive's value and rate at t = 0: all
that :func:`comparisons.mujoco_rollout.initial_state` depends on) is computed once, so the points
of a chunk that differ only in ``omega`` share their initial state instead of each paying for the
fluid plugin's per-MjData set-up and the zero-momentum solve. A model's checks are made once, when
it is built (:class:`_Built` keeps the fluid declaration they read), and what a chunk's rows of one
model share (the measured columns, the contact distance, the analytic band) is found once per model
(:class:`_Measured`), which also says what each state contributes to its row (the trace: the
separation and ``xi2``, kept for every step instead of the states).

Every row has a ``status``: ``ok``; ``invalid`` (refused before running,
:func:`~.grid.invalid_reason`); or ``failed`` (MuJoCo or the fluid plugin stopped the physics). A
flagged row keeps its parameters and its ``reason`` and no measurements. How a failure is found in
a ``mujoco.rollout`` result (:mod:`.faults`): every state value must be finite (a fluid plugin
failure in a rollout thread sets the state to NaN) and the time column must advance by exactly
``h`` at every step (when MuJoCo warns about a bad qpos/qvel/qacc/ctrl it resets the data, so time
returns to 0 and qpos to qpos0, and ``mujoco.rollout`` stops stepping that trajectory after any
warning and repeats its state: time stands still); each segment's states are screened at once
(:func:`.faults.faulty`) and only the suspects are examined. A flagged point is run once more
alone over that segment, in the calling thread, for its reason: the fluid plugin's error (which
names the spheres, joint or actuator) or MuJoCo's warning. A call that raises (one MjData: MuJoCo
runs in the calling thread, and a plugin error raises ``mujoco.FatalError``) is rerun point by
point, so only the failing points are lost.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

import hydro_plugin
from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import initial_state, servo_for_joint
from comparisons.sweeps.grid import (
    Numerics,
    invalid_reason,
    line_hold_config,
    model_key,
    parameters,
)
from comparisons.sweeps.measure import MEASURED, band, measure
from comparisons.sweeps.segments import clear_buffers, one_line, simulate
from comparisons.sweeps.source import ModelFile, separation
from hydro_plugin.declaration import FluidModel
from mjcf import builder

#: Models kept per process between chunks.
_MODEL_CACHE_SIZE = 32
_LOCK = threading.Lock()
_MODELS: OrderedDict[tuple, _Built] = OrderedDict()


@dataclass(frozen=True)
class _Built:
    """A compiled model with what its checks found: its fluid declaration, and for the mjcf
    scenario the measured pair (indices into ``fluid.spheres``)."""

    model: mujoco.MjModel
    fluid: FluidModel
    pair: tuple[int, int] = (0, 1)


def _built(
    point: Mapping[str, float], numerics: Numerics, source: ModelFile | None = None
) -> _Built:
    """The model of `point` (built once per process, kept in a small cache): line_hold's
    builder model, or the mjcf scenario's file `source`. Checked as the plugin checks it
    (the declaration, spheres overlapping at the start: errors name the bodies)."""
    where = () if source is None else source.key()
    key = (*model_key(point), *where, numerics.timestep, numerics.integrator)
    if key in _MODELS:
        _MODELS.move_to_end(key)
        return _MODELS[key]
    if source is None:
        model = builder.build_model(line_hold_config(point, numerics))
        built = _Built(model, hydro_plugin.check(model))  # the fluid is the model's plugin
    else:
        model = source.load(numerics.timestep, numerics.integrator)
        built = _Built(model, *source.check(model))
    _MODELS[key] = built
    while len(_MODELS) > _MODEL_CACHE_SIZE:
        _MODELS.popitem(last=False)
    return built


def _model(
    point: Mapping[str, float], numerics: Numerics, source: ModelFile | None = None
) -> mujoco.MjModel:
    """The compiled, checked model of `point` (:func:`_built`)."""
    return _built(point, numerics, source).model


#: Per chunk (cleared when it ends): a scratch MjData per size signature (``MjModel.signature``:
#: the chunk's models share one, as its rollout call requires, which then uses it as a thread's
#: MjData) and the initial states by start.
_DATAS: dict[int, mujoco.MjData] = {}
_STARTS: dict[tuple, np.ndarray] = {}


def clear_models() -> None:
    """Forget the models and the rollout buffers this process keeps for sweeps."""
    with _LOCK:
        _MODELS.clear()
        clear_buffers()


#: A row's status: computed, refused before running, or stopped by MuJoCo or the fluid plugin.
OK, INVALID, FAILED = "ok", "invalid", "failed"
STATUSES = (OK, INVALID, FAILED)


@dataclass
class _Run:
    """A point ready to simulate: its model (with its checked fluid), initial state and servo
    control (:meth:`control`, made segment by segment)."""

    point: Mapping[str, float]
    built: _Built
    state0: np.ndarray
    servo: tuple[int, float, float]  # the driven actuator, kp, kv
    inp: Sinusoid
    #: the control's sample time within each step, in steps: 0 (its start) or 0.5 (midpoint)
    sample: float
    h: float

    @property
    def model(self) -> mujoco.MjModel:
        return self.built.model

    def control(self, a: int, b: int, out: np.ndarray) -> None:
        """The servo control of steps a..b-1 into `out` ((b - a, nu)): the feed-forward
        ``servo_ctrl(xi, xi')`` (:func:`mjcf.builder.servo_ctrl`, vectorised) at each step's
        sample time, zero on the other actuators."""
        actuator, kp, kv = self.servo
        phase = self.inp.omega * (self.h * (np.arange(a, b) + self.sample))
        xi = self.inp.amplitude * np.cos(phase)
        xi_dot = -self.inp.amplitude * self.inp.omega * np.sin(phase)
        out[:] = 0.0
        out[:, actuator] = xi + kv / kp * xi_dot


def flagged_row(
    point: Mapping[str, float], numerics: Numerics, scenario: str, status: str, reason: str
) -> dict[str, object]:
    """The row of a point that has no measurements: its parameters, status and reason."""
    row: dict[str, object] = {n: float(point[n]) for n in parameters(scenario)}
    row.update(T=numerics.T, timestep=numerics.timestep, integrator=numerics.integrator)
    row.update({name: math.nan for name in MEASURED})
    row.update(wall_s=math.nan, status=status, reason=one_line(reason))
    return row


def _prepare(
    point: Mapping[str, float], numerics: Numerics, source: ModelFile | None = None
) -> _Run:
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    built = _built(point, numerics, source)
    model = built.model
    drive = "xi1" if source is None else source.drive
    inp = Sinusoid(float(point["amplitude"]), float(point["omega"]))
    start = (id(model), drive, inp.value(0.0), inp.rate(0.0))  # the model outlives the chunk
    if start not in _STARTS:
        if model.signature not in _DATAS:  # mj_resetData (initial_state) clears what it held
            _DATAS[model.signature] = mujoco.MjData(model)
        data = _DATAS[model.signature]
        # checks that no two spheres overlap; the declaration as _built read it
        initial_state(model, data, {drive: inp}, fluid=built.fluid)
        _STARTS[start] = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, _STARTS[start], spec)
    actuator = servo_for_joint(model, drive)
    kp, kv = builder.servo_gains(model, actuator)
    # |ctrl| <= |amplitude| (1 + |kv / kp| |omega|): finite bound, finite control
    if kp == 0.0 or not math.isfinite(abs(inp.amplitude) * (1.0 + abs(kv / kp * inp.omega))):
        raise ValueError("the servo control is not finite")
    # control held over each step: sampled at its start (Euler, as the project's rollout does)
    # or at its midpoint (RK4, the hold's second-order choice)
    sample = 0.5 if numerics.integrator == "rk4" else 0.0
    servo = (actuator, kp, kv)
    state = _STARTS[start].copy()
    return _Run(point, built, state, servo, inp, sample, numerics.timestep)


@dataclass(frozen=True)
class _Measured:
    """What a chunk's rows of one model share: the measured coordinates' state columns
    (line_hold: the slide coordinates x1, x2, xi2; None for the mjcf scenario, whose separation
    needs MuJoCo's kinematics, on `scratch`), the contact distance R1 + R2 and the analytic band
    (which does not depend on the input, :func:`.measure.band`)."""

    built: _Built
    columns: tuple[int, int, int] | None
    radii: float
    band: tuple[float, float]
    scratch: mujoco.MjData | None = None

    @classmethod
    def of(cls, run: _Run, numerics: Numerics, source: ModelFile | None) -> _Measured:
        built, model = run.built, run.model
        if source is None:
            columns = tuple(1 + int(model.joint(n).qposadr[0]) for n in ("x1", "x2", "xi2"))
            radii = sum(float(model.geom(f"shell{i}").size[0]) for i in (1, 2))
            lines = band(line_hold_config(run.point, numerics), float(run.point["damping"]))
            return cls(built, columns, radii, lines)
        radii = sum(built.fluid.spheres[i].R for i in built.pair)
        return cls(built, None, radii, (math.nan, math.nan), mujoco.MjData(model))

    def trace(self, states: np.ndarray, out: np.ndarray) -> None:
        """What the row needs of `states` ((k, nstate): time, qpos, qvel, ...) into `out`
        ((k, TRACE_WIDTH)): the separation d, and xi2 (line_hold; NaN for the mjcf scenario)."""
        if self.columns is not None:  # line_hold: the spheres' slide coordinates along x
            x1, x2, xi2 = self.columns
            np.subtract(states[:, x2], states[:, x1], out=out[:, 0])
            out[:, 1] = states[:, xi2]
        else:  # any joints: the pair's centre distance by MuJoCo's kinematics
            qpos = states[:, 1 : 1 + self.built.model.nq]
            out[:, 0] = separation(
                self.built.model, self.built.fluid, self.built.pair, qpos, self.scratch
            )
            out[:, 1] = math.nan

    def row(
        self, run: _Run, trace: np.ndarray, numerics: Numerics, scenario: str
    ) -> dict[str, object]:
        """The row of `run`, of its `trace` (:meth:`trace` of its initial state, then of each
        step's)."""
        d = trace[:, 0]
        xi2 = trace[:, 1] if self.columns is not None else np.zeros(0)  # mjcf: xi2_max NaN
        point, h = run.point, numerics.timestep
        row: dict[str, object] = {n: float(point[n]) for n in parameters(scenario)}
        row.update(T=numerics.T, timestep=h, integrator=numerics.integrator)
        row.update(measure(d, xi2, h, float(point["omega"]), self.radii))
        row.update(band_lo=self.band[0], band_hi=self.band[1], status=OK, reason="")
        return row


#: Columns of a run's trace (_Measured.trace).
TRACE_WIDTH = 2


def run_chunk(
    chunk: Sequence[Mapping[str, float]],
    numerics: Numerics = Numerics(),  # noqa: B008 (frozen)
    threads: int | None = None,
    scenario: str = "line_hold",
    source: ModelFile | None = None,
    engine: str = "rollout",
) -> list[dict[str, object]]:
    """Simulate the points of `chunk` together (one ``mujoco.rollout`` call per segment); their
    rows, in order, each with its ``status`` (``ok``, ``invalid``, ``failed``) and ``reason``.

    This is the unit of work of a sweep and the task sent to an executor: it needs nothing but
    its arguments (models are built in the process that runs it). `source`: the mjcf
    scenario's model file. `engine`: what steps the points (:data:`.segments.ENGINES`). A model
    that cannot be simulated (a bad fluid declaration, spheres overlapping at the start) makes
    every point ``invalid`` with the error, which names the body.
    """
    parameters(scenario)
    if not chunk:
        return []
    threads = max(1, int(threads or os.cpu_count() or 1))
    h = numerics.timestep
    with _LOCK:
        start = time.perf_counter()
        rows: list[dict[str, object] | None] = [None] * len(chunk)
        runs: list[tuple[int, _Run]] = []
        try:
            for index, point in enumerate(chunk):
                reason = invalid_reason(point, numerics, scenario, source)
                if reason is None:
                    try:
                        args = (point, numerics) if source is None else (point, numerics, source)
                        runs.append((index, _prepare(*args)))
                    except (KeyError, ValueError, mujoco.FatalError) as exc:
                        reason = str(exc.args[0]) if isinstance(exc, KeyError) else str(exc)
                if reason is not None:
                    rows[index] = flagged_row(point, numerics, scenario, INVALID, reason)
        finally:
            scratch = next(iter(_DATAS.values()), None)
            _DATAS.clear()
            _STARTS.clear()
        simulated = [r for _, r in runs]
        per_model: dict[int, _Measured] = {}
        for run in simulated:
            if id(run.model) not in per_model:
                per_model[id(run.model)] = _Measured.of(run, numerics, source)
        measured = [per_model[id(run.model)] for run in simulated]

        def trace(i: int, states: np.ndarray, out: np.ndarray) -> None:
            measured[i].trace(states, out)

        results = []
        if runs:
            nstep = numerics.nstep
            results = simulate(simulated, nstep, trace, TRACE_WIDTH, threads, h, scratch, engine)
        for (index, run), (traj, fault), m in zip(runs, results, measured, strict=True):
            if fault is not None:
                rows[index] = flagged_row(run.point, numerics, scenario, FAILED, fault)
            else:
                rows[index] = m.row(run, traj, numerics, scenario)
        wall = (time.perf_counter() - start) / max(1, len(runs))
    for row in rows:
        if row["status"] != INVALID:
            row["wall_s"] = wall
    return rows
