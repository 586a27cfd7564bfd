"""A chunk's trajectories, rolled out together in segments of steps (:func:`simulate`).

One ``mujoco.rollout`` call per segment for all the chunk's runs (MuJoCo's C loop, ``threads``
threads, one model per trajectory); each segment starts from the full physics state at which the
last one ended, so a run's trajectory is the one a single call over the whole horizon gives:
bitwise when no constraint row is active at a segment's start (``mujoco.rollout`` zeroes
``qacc_warmstart`` at each call, so a contact or limit active there starts the constraint solver
cold, which changes its solution only within the solver's tolerance). A segment holds at most
:data:`SEGMENT_BYTES` of states, whatever the horizon (one call for 40 runs of 300 s of line_hold
would hold 860 MB of states). What the rows need of each state, the *trace*
(:class:`~.chunk._Measured`: the separation and ``xi2``, 16 bytes per step and run), is kept; the
states are not.

Failures (:mod:`.faults`): each segment's states are screened at once and only the suspects are
examined. A faulty run is flagged with its reason and leaves the chunk; the others go on. A run
flagged in a call of several is rerun alone over that segment, in the calling thread, for the
reason: the fluid plugin's error (which names the spheres, joint or actuator) or MuJoCo's
warning. A call that raises (one thread: MuJoCo runs in the calling thread, and a plugin error
raises ``mujoco.FatalError``) is repeated run by run, so only the failing runs are lost. Each
call rolls one step further and drops it (:func:`_segment`): ``mujoco.rollout`` shows a warning
only at the step after it, and each call clears the warning counters.

With ``engine="batch"`` a ``mujoco.batch.Batch`` of the chunk steps the segments instead: each
simulation keeps its own state row from one segment to the next, the warm start included, and
Batch's warning counters, which persist, show a warning at a segment's last step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout  # its rollout looked up at each call: tests wrap it

from comparisons.sweeps.faults import faulty, trajectory_fault

#: The most bytes of states one segment's ``mujoco.rollout`` call writes (all runs together).
SEGMENT_BYTES = 32 << 20
FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS

#: Per process: the segments' control, state and sensor arrays and the traces, reused by
#: consecutive chunks (flat, so that a shorter segment or fewer runs take a contiguous prefix). A
#: fresh array of this size per chunk (10-100 MB) fragments the heap against the rows kept
#: between chunks: a 10,000-point sweep's RSS grew by ~200 MiB.
_BUFFERS: dict[str, np.ndarray] = {}


def buffer(name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A C-contiguous array of `shape` in the reusable buffer `name` (contents undefined)."""
    size = math.prod(shape)
    if name not in _BUFFERS or _BUFFERS[name].size < size:
        _BUFFERS.pop(name, None)
        _BUFFERS[name] = np.empty(size)
    return _BUFFERS[name][:size].reshape(shape)


def clear_buffers() -> None:
    """Forget the arrays this process keeps for segments."""
    _BUFFERS.clear()


class Run(Protocol):
    """What a trajectory needs: its model, initial full physics state and control."""

    @property
    def model(self) -> mujoco.MjModel: ...

    @property
    def state0(self) -> np.ndarray: ...

    def control(self, a: int, b: int, out: np.ndarray) -> None:
        """The control of steps a..b-1 into `out`, (b - a, nu)."""


#: trace(i, states, out): what the rows need of run i's `states` ((k, nstate)) into `out` ((k, w)).
Trace = Callable[[int, np.ndarray, np.ndarray], None]


def one_line(text: object) -> str:
    return " ".join(str(text).split())


def _named(warnings: np.ndarray, lastinfo: np.ndarray) -> str:
    """The warnings of indices `warnings` (mjtWarning), with their last info, in words."""
    return ", ".join(f"{mujoco.mjtWarning(w).name} (index {int(lastinfo[w])})" for w in warnings)


def warnings_of(data: mujoco.MjData) -> str:
    """MuJoCo's warnings counted in `data`, in words ("" if none)."""
    counted = [(w.number, w.lastinfo) for w in data.warning[: int(mujoco.mjtWarning.mjNWARNING)]]
    number, lastinfo = np.array(counted, dtype=np.int64).reshape(-1, 2).T
    return _named(np.flatnonzero(number), lastinfo)


def _call(
    runs: Sequence[Run], start: np.ndarray, a: int, b: int, datas: list, fresh: bool, extra: bool
) -> np.ndarray:
    """The states after steps a..b-1 of `runs` from `start` ((len, nstate)), and after step b
    too with `extra`: one call of ``mujoco.rollout``, into the reused buffers or (`fresh`) new
    arrays."""
    model = runs[0].model
    shape = (len(runs), b - a + extra)
    nstate = mujoco.mj_stateSize(model, FULL)

    def array(name: str, width: int) -> np.ndarray:
        return np.empty((*shape, width)) if fresh else buffer(name, (*shape, width))

    control = array("ctrl", model.nu)
    for k, run in enumerate(runs):
        run.control(a, b + extra, control[k])
    outputs = {"state": array("state", nstate)}
    if model.nsensordata:
        outputs["sensordata"] = array("sensordata", model.nsensordata)
    mj_rollout.rollout([r.model for r in runs], datas, start, control, **outputs)
    return outputs["state"]


def _segment(
    runs: Sequence[Run],
    start: np.ndarray,
    a: int,
    b: int,
    datas: list,
    h: float,
    fresh: bool,
    extra: bool = True,
) -> list[tuple[np.ndarray | None, str | None]]:
    """(states of steps a..b-1, or None; fault or None) per run (the module docstring).

    Each call rolls one step further (`extra`), for one thing only: ``mujoco.rollout`` notices a
    warning at the step after it (it stops stepping there and time stands still), and a call
    clears the warning counters, so a warning at a segment's last step would otherwise pass
    unseen. The extra step is the next segment's (or past the horizon): what it computes is
    dropped, and an error it raises alone is retried without it."""
    steps = b - a
    try:
        states = _call(runs, start, a, b, datas, fresh, extra)
    except mujoco.FatalError as exc:
        if len(runs) == 1:
            if extra:  # the error may be the extra step's: not this segment's to report
                return _segment(runs, start, a, b, datas, h, fresh, False)
            return [(None, f"MuJoCo error: {one_line(exc)}")]
        return [
            _segment([run], start[k : k + 1], a, b, datas[:1], h, True, extra)[0]
            for k, run in enumerate(runs)
        ]
    real = states[:, :steps]
    results: list[tuple[np.ndarray | None, str | None]] = []
    suspect = faulty(real, start[:, 0], h)
    # warned at the segment's last step: time stood still at the extra one
    stopped = states[:, steps, 0] == states[:, steps - 1, 0] if extra else np.zeros(len(runs))
    for k, run in enumerate(runs):
        t0 = float(start[k, 0])
        fault = trajectory_fault(real[k], t0, h, a) if suspect[k] else None
        if fault is None and stopped[k]:
            fault = trajectory_fault(states[k], t0, h, a)
        if fault is not None:
            if len(runs) == 1:
                warned = warnings_of(datas[0])
                fault += f"; MuJoCo warned: {warned}" if warned else ""
            else:  # alone, in this thread: the plugin's error or MuJoCo's warning, by name
                _, alone = _segment([run], start[k : k + 1], a, b, datas[:1], h, True, extra)[0]
                fault = alone or fault
        results.append((None, fault) if fault is not None else (real[k], None))
    return results


def _batch_segment(
    batch: mujoco.batch.Batch,
    runs: Sequence[Run],
    live: list[int],
    start: np.ndarray,
    a: int,
    b: int,
    datas: list,
    h: float,
) -> list[tuple[np.ndarray | None, str | None]]:
    """:func:`_segment` through `batch`, for its simulations `live` (each continues from its own
    state row, the solver's warm start included): a simulation MuJoCo or the plugin raised in is
    flagged with its message; a suspect is rerun alone through ``mujoco.rollout``, for the
    reason. Batch keeps the warning counters across calls and stops a simulation at the step
    after a warning, so a rise with no fault in the states is a warning at the segment's last
    step."""
    model = runs[live[0]].model
    control = buffer("ctrl", (len(live), b - a, model.nu))
    for k, i in enumerate(live):
        runs[i].control(a, b, control[k])
    states = buffer("state", (len(live), b - a, mujoco.mj_stateSize(model, FULL)))
    raised: dict[int, str] = {}
    counted = batch.warning[live, :, 1].copy()  # mjWarningStat: lastinfo, number
    try:
        batch.rollout(b - a, control, record=(FULL,), ids=np.array(live), out={FULL: states})
    except mujoco.batch.SimulationError as exc:
        raised = {int(i): batch.error(int(i)) for i in exc.ids}
    results: list[tuple[np.ndarray | None, str | None]] = []
    suspect = faulty(states, start[live, 0], h)
    for k, i in enumerate(live):
        if i in raised:
            results.append((None, f"MuJoCo error: {one_line(raised[i])}"))
            continue
        fault = trajectory_fault(states[k], float(start[i, 0]), h, a) if suspect[k] else None
        warned = _named(np.flatnonzero(batch.warning[i, :, 1] > counted[k]), batch.warning[i, :, 0])
        if fault is None and warned:  # at the last step: Batch stops a simulation at the next
            fault = f"MuJoCo warned at step {b} (t = {float(states[k, -1, 0]):.6g}): {warned}"
        elif fault is not None:
            _, alone = _segment([runs[i]], start[i : i + 1], a, b, datas[:1], h, True)[0]
            fault = alone or fault
        results.append((None, fault) if fault is not None else (states[k], None))
    return results


def _batch(runs: Sequence[Run], start: np.ndarray, threads: int, data: mujoco.MjData):
    """A ``mujoco.batch.Batch`` of the runs on their models, each row at its initial state as
    ``mujoco.rollout`` starts one (the other inputs and the warm start zero)."""
    from mujoco import batch as mj_batch

    batch = mj_batch.Batch(runs[0].model, len(runs), nthread=threads)
    batch.set_models([r.model for r in runs])
    for i, run in enumerate(runs):
        mujoco.mj_resetData(run.model, data)
        mujoco.mj_setState(run.model, data, start[i], FULL)
        mujoco.mj_getState(run.model, data, batch.state[i], mujoco.mjtState.mjSTATE_INTEGRATION)
    return batch


#: How a chunk's runs are stepped: ``mujoco.rollout`` or ``mujoco.batch.Batch``.
ENGINES = ("rollout", "batch")


def check_engine(engine: str) -> None:
    """Raise ValueError unless `engine` is one of :data:`ENGINES`."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}; got {engine!r}")


def simulate(
    runs: Sequence[Run],
    nstep: int,
    trace: Trace,
    width: int,
    threads: int,
    h: float,
    scratch: mujoco.MjData | None = None,
    engine: str = "rollout",
) -> list[tuple[np.ndarray | None, str | None]]:
    """(trace, fault) per run: `nstep` steps of `h` of every run, in segments; a run's trace is
    (nstep + 1, width), its initial state's then each step's (a view into a reused buffer until
    the next chunk), None if it failed. `scratch`: an MjData of the runs' size signature, used as
    the first thread's (a rollout sets each trajectory's whole state). `engine`: one of
    :data:`ENGINES`."""
    check_engine(engine)
    model = runs[0].model
    count = 1 if engine == "batch" else min(threads, len(runs))
    datas = [scratch] if scratch is not None and scratch.signature == model.signature else []
    datas += [mujoco.MjData(model) for _ in range(count - len(datas))]
    per_step = 8 * len(runs) * mujoco.mj_stateSize(model, FULL)
    steps = max(1, min(nstep, SEGMENT_BYTES // per_step - 1))  # (and the extra step)
    traces = buffer("trace", (len(runs), nstep + 1, width))
    start = np.array([r.state0 for r in runs])
    for i in range(len(runs)):
        trace(i, start[i : i + 1], traces[i, :1])
    faults: list[str | None] = [None] * len(runs)
    batch = _batch(runs, start, threads, datas[0]) if engine == "batch" else None
    for a in range(0, nstep, steps):
        b = min(nstep, a + steps)
        live = [i for i, fault in enumerate(faults) if fault is None]
        if not live:
            break
        if batch is not None:
            results = _batch_segment(batch, runs, live, start, a, b, datas, h)
        else:
            results = _segment([runs[i] for i in live], start[live], a, b, datas, h, False)
        for i, (states, fault) in zip(live, results, strict=True):
            if fault is not None:
                faults[i] = fault
                continue
            trace(i, states, traces[i, 1 + a : 1 + b])
            start[i] = states[-1]
    return [(traces[i] if f is None else None, f) for i, f in enumerate(faults)]
