"""Parameter sweeps: grids of MuJoCo rollouts with the fluid plugin, one number per grid point.

    python -m comparisons.sweeps --omega 2:4:41 --k 20:60:21 --T 30 --out sweeps/line_hold

Scenario ``line_hold``
----------------------
``mjcf.builder.line_compliant``: xi1 = A cos(omega t) commanded, xi2 on a spring (stiffness ``k``,
``damping``), spheres of radius 2 on the x axis starting at x0 = (-d0/2, d0/2). Grid parameters
(:data:`LINE_HOLD_PARAMETERS`, with their defaults): ``omega`` (input frequency, rad/s),
``k``, ``damping``, ``mu1``, ``mu2`` (internal masses; ``mu2`` sets the mass ratio),
``d0`` (initial separation) and ``amplitude`` (A). The initial state is the project's convention
(:func:`comparisons.mujoco_rollout.initial_state`: spheres at x0, xi1 = A moving with its input,
xi2 at rest at 0, zero sphere momenta).

The measured quantity: the drift rate
-------------------------------------
The separation ``d(t) = x2 - x1`` oscillates at the input frequency about a slowly moving mean.
It is averaged over exactly one input period (a running boxcar of ``round(2 pi / (omega h))``
steps, so the input's harmonics cancel), and the *drift rate* is the least-squares slope of that
period mean against time over the whole run (over the part before contact, if the spheres touch):
negative = attraction, positive = repulsion, in length units per second. The rows also keep the
first and last period means (``d_start``, ``d_end``), the contact time (``R1 + R2`` reached;
empty if never) and the largest ``|xi2|`` (the compliant mass's joint range is +-1.7: a value
there means it hit its stop). ``band_lo``/``band_hi`` are the paper's analytic attraction band
(:func:`comparisons.transfer.attraction_band`, linear response at ``d0`` with the point's
damping; empty when there is none).

Execution
---------
Grid points are sorted by model (one compiled MjModel per distinct ``k, damping, mu1, mu2, d0``;
``omega`` and ``amplitude`` only change the control sequence) and cut into chunks of
``chunk_size`` points. A chunk is one call of ``mujoco.rollout.rollout`` (MuJoCo's C loop,
``threads`` threads, one model per trajectory) with the compiled fluid callback (numba, no GIL;
the Python callback works too, serially). The servo control is the feed-forward
``servo_ctrl(xi, xi')`` of :func:`mjcf.builder.servo_ctrl` sampled at each step's start time,
which is exactly what :func:`comparisons.mujoco_rollout.rollout` applies with Euler (its control
callback runs once per step at the step's time). With RK4 the control is held over the step
(the project's rollout evaluates it at every stage) and sampled at the step's midpoint.

Sweeps default to Euler at ``h = 1e-3``, twice the project's default step, at half the cost:
over 30 s at six points (``scripts/bench_sweep.py --accuracy``) its drift rates are within
1.2e-3 (relative; 3.4e-6 absolute) of Euler at the default ``h = 5e-4`` and within 2.1e-3
(3.7e-6) of the independent reference (``comparisons.reference``), against 1.2e-3 (1.2e-6) for
``h = 5e-4``. RK4 is not better here: its held control (``mujoco.rollout`` cannot evaluate the
command at RK4's stages, and the servo's bandwidth scales with 1/h) leaves a bias of up to 1 %
that does not shrink with h, at three times Euler's cost.

Output, resume and clusters
---------------------------
``out/results.csv``: one row per finished point (parameters, ``T``, ``timestep``,
``integrator``, the measurements above and ``wall_s``: the wall time of the point's chunk divided
by its number of points). Rows are appended and flushed as chunks finish, so an interrupted sweep
loses only its running chunks; a rerun reads the file and computes only the points whose
parameters and numerics are not in it (a truncated last line is dropped). ``out/heatmap*.png``:
the drift rate over two swept parameters (default the first two swept; one figure per
combination of the others, at most :data:`MAX_HEATMAPS`), with the analytic band's edges drawn
over it. ``out/sweep.json``: the grid and numerics of the last run.

``executor``: any ``concurrent.futures.Executor`` or a ``distributed.Client`` (``--scheduler
tcp://host:8786`` makes one); each chunk becomes a task that returns its rows, written as they
come back. Results are identical to a local run (the same chunks, the same deterministic
computation). One chunk runs at a time per process (a lock: installing and removing fluid
callbacks is process-wide), so give each worker process ``threads`` cores.
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import json
import math
import os
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

import hydro_plugin
from comparisons import transfer
from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import initial_state, servo_for_joint
from mjcf import builder

__all__ = [
    "LINE_HOLD_PARAMETERS",
    "clear_models",
    "line_hold_config",
    "SCENARIOS",
    "Numerics",
    "SweepResult",
    "drift_rate",
    "heatmaps",
    "load_rows",
    "main",
    "parse_axis",
    "points",
    "run_chunk",
    "run_sweep",
]

#: line_hold's grid parameters and their defaults (Fig. 4/5-like: mu = 5, k = 45, d0 = 8, A = 1).
LINE_HOLD_PARAMETERS: dict[str, float] = {
    "omega": 3.2,
    "k": 45.0,
    "damping": 0.0,
    "mu1": 5.0,
    "mu2": 5.0,
    "d0": 8.0,
    "amplitude": 1.0,
}
#: Parameters that change the model (the rest change only the control sequence).
_MODEL_PARAMETERS = ("k", "damping", "mu1", "mu2", "d0")
SCENARIOS = {"line_hold": LINE_HOLD_PARAMETERS}

MEASURED = ("drift_rate", "d_start", "d_end", "contact_time", "xi2_max", "band_lo", "band_hi")
NUMERICS = ("T", "timestep", "integrator")
#: Heatmaps drawn at most per sweep (one per combination of the parameters not on the axes).
MAX_HEATMAPS = 12
#: Installed models kept per process between chunks (the compiled callback serves 64 at most).
_MODEL_CACHE_SIZE = 32


@dataclass(frozen=True)
class Numerics:
    """How each point is simulated: horizon ``T`` (s), ``timestep`` (s), ``integrator``."""

    T: float = 30.0
    timestep: float = 1e-3
    integrator: str = "euler"
    implementation: str = "auto"  # fluid callback, see hydro_plugin.install

    def __post_init__(self) -> None:
        object.__setattr__(self, "T", float(self.T))
        object.__setattr__(self, "timestep", float(self.timestep))
        if not (math.isfinite(self.T) and self.T > 0):
            raise ValueError(f"T must be positive, got {self.T!r}")
        if not (math.isfinite(self.timestep) and self.timestep > 0):
            raise ValueError(f"timestep must be positive, got {self.timestep!r}")
        if self.integrator not in builder.INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(builder.INTEGRATORS)}")

    @property
    def nstep(self) -> int:
        return int(round(self.T / self.timestep))


# --------------------------------------------------------------------------- the grid


def parse_axis(text: str) -> list[float]:
    """``"2:4:41"`` -> 41 values from 2 to 4 (linspace); ``"1,2.5,3"`` -> a list; ``"3.2"``."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"a range is start:stop:count, got {text!r}")
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        if count < 1:
            raise ValueError(f"a range needs at least one value, got {text!r}")
        return [float(v) for v in np.linspace(start, stop, count)]
    return [float(v) for v in text.split(",") if v.strip()]


def points(
    scenario: str = "line_hold", grid: Mapping[str, Sequence[float]] | None = None
) -> list[dict[str, float]]:
    """The grid's points: the product of the given values (others at their defaults)."""
    defaults = _parameters(scenario)
    grid = dict(grid or {})
    unknown = set(grid) - set(defaults)
    if unknown:
        raise ValueError(
            f"{scenario} has no parameter(s) {sorted(unknown)}; its parameters: {list(defaults)}"
        )
    axes = {
        name: [float(v) for v in grid.get(name, [default])] for name, default in defaults.items()
    }
    for name, values in axes.items():
        if not values:
            raise ValueError(f"parameter {name} has no values")
    names = list(axes)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*axes.values())]


def _parameters(scenario: str) -> dict[str, float]:
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {sorted(SCENARIOS)}")
    return SCENARIOS[scenario]


def _key(point: Mapping[str, object], numerics: Numerics, scenario: str) -> tuple:
    names = list(_parameters(scenario))
    return (
        *(float(point[n]) for n in names),
        float(point.get("T", numerics.T)),
        float(point.get("timestep", numerics.timestep)),
        str(point.get("integrator", numerics.integrator)),
    )


def _model_key(point: Mapping[str, float]) -> tuple[float, ...]:
    return tuple(float(point[n]) for n in _MODEL_PARAMETERS)


def line_hold_config(point: Mapping[str, float], numerics: Numerics) -> builder.SystemConfig:
    """The ``line_compliant`` configuration of a line_hold grid point."""
    d0 = float(point["d0"])
    return builder.line_compliant(
        mu=(float(point["mu1"]), float(point["mu2"])),
        k=float(point["k"]),
        damping=float(point["damping"]),
        x0=(-d0 / 2.0, d0 / 2.0),
        timestep=numerics.timestep,
        integrator=numerics.integrator,
    )


# --------------------------------------------------------------------------- measuring


def drift_rate(d: np.ndarray, h: float, omega: float) -> float:
    """Least-squares slope of the one-period running mean of `d` (sampled every `h` from t = 0).

    NaN when the run is shorter than two input periods.
    """
    window = max(1, int(round(2.0 * math.pi / (omega * h))))
    if d.size < 2 * window:
        return math.nan
    csum = np.concatenate(([0.0], np.cumsum(d)))
    mean = (csum[window:] - csum[:-window]) / window
    t = h * (np.arange(mean.size) + 0.5 * (window - 1))
    t = t - t.mean()
    # elementwise sums, not np.dot: a BLAS call here costs milliseconds on a busy machine
    return float((t * (mean - mean.mean())).sum() / (t * t).sum())


def _measure(
    d: np.ndarray, xi2: np.ndarray, h: float, omega: float, contact_distance: float
) -> dict[str, float]:
    touching = np.flatnonzero(d <= contact_distance)
    contact_time = math.nan
    if touching.size:
        contact_time = float(touching[0] * h)
        d, xi2 = d[: touching[0]], xi2[: touching[0]]
    window = max(1, int(round(2.0 * math.pi / (omega * h))))
    finite = bool(np.all(np.isfinite(d)))
    return {
        "drift_rate": drift_rate(d, h, omega) if finite else math.nan,
        "d_start": float(d[:window].mean()) if d.size >= window and finite else math.nan,
        "d_end": float(d[-window:].mean()) if d.size >= window and finite else math.nan,
        "contact_time": contact_time,
        "xi2_max": float(np.abs(xi2).max()) if xi2.size else math.nan,
    }


def _band(config: builder.SystemConfig, damping: float) -> tuple[float, float]:
    band = transfer.attraction_band(config, damping)
    return (math.nan, math.nan) if band is None else (float(band[0]), float(band[1]))


# --------------------------------------------------------------------------- running chunks

_LOCK = threading.Lock()
_MODELS: OrderedDict[tuple, tuple[mujoco.MjModel, object]] = OrderedDict()


def _model(point: Mapping[str, float], numerics: Numerics) -> mujoco.MjModel:
    """The installed model of `point` (built once per process, kept in a small cache)."""
    key = (*_model_key(point), numerics.timestep, numerics.integrator, numerics.implementation)
    if any(k[-1] != numerics.implementation for k in _MODELS):  # one implementation at a time
        while _MODELS:
            _MODELS.popitem(last=False)[1][1].uninstall()
    if key in _MODELS:
        _MODELS.move_to_end(key)
        return _MODELS[key][0]
    model = builder.build_model(line_hold_config(point, numerics))
    plugin = hydro_plugin.install(model, numerics.implementation)
    _MODELS[key] = (model, plugin)
    while len(_MODELS) > _MODEL_CACHE_SIZE:
        _, (_, old) = _MODELS.popitem(last=False)
        old.uninstall()
    return model


def clear_models() -> None:
    """Uninstall and forget the models this process built for sweeps."""
    with _LOCK:
        while _MODELS:
            _, (_, plugin) = _MODELS.popitem(last=False)
            plugin.uninstall()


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

    _parameters(scenario)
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
            lo, hi = _band(config, float(point["damping"]))
            row: dict[str, object] = {n: float(point[n]) for n in _parameters(scenario)}
            row.update(T=numerics.T, timestep=h, integrator=numerics.integrator)
            row.update(_measure(x2 - x1, xi2, h, float(point["omega"]), radii))
            row.update(band_lo=lo, band_hi=hi)
            rows.append(row)
        wall = (time.perf_counter() - start) / len(chunk)
    for row in rows:
        row["wall_s"] = wall
    return rows


# --------------------------------------------------------------------------- the CSV


def _columns(scenario: str) -> list[str]:
    return [*_parameters(scenario), *NUMERICS, *MEASURED, "wall_s"]


def _format(value: object) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def load_rows(path: Path | str) -> list[dict[str, object]]:
    """The rows of a sweep CSV (floats; empty cells are NaN). A truncated last line is dropped."""
    path = Path(path)
    if not path.exists():
        return []
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = []
    for raw in csv.DictReader(io.StringIO(text)):
        row: dict[str, object] = {}
        for name, value in raw.items():
            if name == "integrator":
                row[name] = value
            else:
                row[name] = math.nan if value in ("", None) else float(value)
        rows.append(row)
    return rows


def _repair(path: Path, columns: list[str]) -> None:
    """Drop a partial last line (an interrupted write) and check the header."""
    if not path.exists() or path.stat().st_size == 0:
        path.write_text(",".join(columns) + "\n")
        return
    text = path.read_text()
    if not text.endswith("\n"):
        path.write_text(text[: text.rfind("\n") + 1])
        text = path.read_text()
    header = text.split("\n", 1)[0].split(",")
    if header != columns:
        raise ValueError(f"{path} has columns {header}, expected {columns}: use another --out")


class _Writer:
    def __init__(self, path: Path, columns: list[str]) -> None:
        self.columns = columns
        self.file = path.open("a", newline="")

    def write(self, rows: Iterable[Mapping[str, object]]) -> None:
        for row in rows:
            self.file.write(",".join(_format(row[c]) for c in self.columns) + "\n")
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.file.close()


# --------------------------------------------------------------------------- the sweep


@dataclass
class SweepResult:
    """The rows of the requested grid (in grid order), how many were computed now, the files."""

    rows: list[dict[str, object]]
    computed: int
    skipped: int
    wall_s: float
    csv: Path | None = None
    figures: list[Path] = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        return np.array([row[name] for row in self.rows])


def _chunks(todo: list[dict[str, float]], chunk_size: int) -> list[list[dict[str, float]]]:
    todo = sorted(todo, key=lambda p: (_model_key(p), p["amplitude"], p["omega"]))
    return [todo[i : i + chunk_size] for i in range(0, len(todo), chunk_size)]


def _is_dask(executor: object) -> bool:
    return type(executor).__module__.split(".")[0] == "distributed"


def _execute(
    chunks: list[list[dict[str, float]]],
    numerics: Numerics,
    threads: int | None,
    scenario: str,
    executor: object | None,
) -> Iterable[list[dict[str, object]]]:
    """Rows of each chunk, as chunks finish."""
    if executor is None:
        try:
            for chunk in chunks:
                yield run_chunk(chunk, numerics, threads, scenario)
        finally:
            clear_models()  # leave no fluid plugin installed in the caller's process
        return
    futures = [executor.submit(run_chunk, chunk, numerics, threads, scenario) for chunk in chunks]
    if _is_dask(executor):
        from distributed import as_completed
    else:
        from concurrent.futures import as_completed
    for future in as_completed(futures):
        yield future.result()


def run_sweep(
    grid: Mapping[str, Sequence[float]] | None = None,
    out: Path | str | None = None,
    *,
    scenario: str = "line_hold",
    numerics: Numerics = Numerics(),  # noqa: B008 (frozen)
    threads: int | None = None,
    chunk_size: int = 40,
    executor: object | None = None,
    progress: bool = True,
    axes: tuple[str, str] | None = None,
    limit: int | None = None,
) -> SweepResult:
    """Run the grid (values per parameter name; the others at their defaults).

    With `out`, rows go to ``out/results.csv`` as chunks finish, points already there are skipped
    and heatmaps are drawn (``axes``: the two parameters on x and y, default the first two
    swept). `threads`: MuJoCo rollout threads per chunk (default: all CPUs). `executor`: a
    ``concurrent.futures`` executor or ``distributed.Client`` to run the chunks on. `limit`:
    compute at most this many new points (then stop, as an interrupted run would).
    """
    if chunk_size < 1:
        raise ValueError("chunk_size must be >= 1")
    grid_points = points(scenario, grid)
    columns = _columns(scenario)
    done: dict[tuple, dict[str, object]] = {}
    csv_path = None
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        csv_path = out / "results.csv"
        _repair(csv_path, columns)
        for row in load_rows(csv_path):
            done[_key(row, numerics, scenario)] = row
        (out / "sweep.json").write_text(
            json.dumps(
                {
                    "scenario": scenario,
                    "grid": {k: list(map(float, v)) for k, v in (grid or {}).items()},
                    "numerics": asdict(numerics),
                },
                indent=2,
            )
            + "\n"
        )
    wanted = {}
    for p in grid_points:
        wanted.setdefault(_key(p, numerics, scenario), p)
    todo = [p for k, p in wanted.items() if k not in done]
    skipped = len(wanted) - len(todo)
    if limit is not None:
        todo = todo[: max(0, limit)]
    chunks = _chunks(todo, chunk_size)
    writer = _Writer(csv_path, columns) if csv_path is not None else None
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="pt", desc=scenario, file=sys.stderr)
    start = time.perf_counter()
    computed = 0
    try:
        for rows in _execute(chunks, numerics, threads, scenario, executor):
            if writer is not None:
                writer.write(rows)
            for row in rows:
                done[_key(row, numerics, scenario)] = row
            computed += len(rows)
            if bar is not None:
                bar.update(len(rows))
    finally:
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    rows = [done[k] for k in wanted if k in done]
    result = SweepResult(rows=rows, computed=computed, skipped=skipped, wall_s=wall, csv=csv_path)
    if out is not None and rows:
        result.figures = heatmaps(rows, out, scenario=scenario, grid=grid, axes=axes)
    return result


# --------------------------------------------------------------------------- heatmaps


def _swept(scenario: str, grid: Mapping[str, Sequence[float]] | None) -> list[str]:
    return [n for n in _parameters(scenario) if len(set((grid or {}).get(n, []))) > 1]


def heatmaps(
    rows: Sequence[Mapping[str, object]],
    out: Path | str,
    *,
    scenario: str = "line_hold",
    grid: Mapping[str, Sequence[float]] | None = None,
    axes: tuple[str, str] | None = None,
) -> list[Path]:
    """Drift-rate heatmaps of `rows` over `axes` with the analytic attraction band on top.

    One figure per combination of the other swept parameters (``heatmap.png`` when there are
    none), at most :data:`MAX_HEATMAPS`; with a single swept parameter, a line plot
    (``heatmap.png``); with none, nothing. Returns the paths written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    out = Path(out)
    swept = _swept(scenario, grid)
    if axes is None:
        if len(swept) < 2:
            return _line_plot(rows, out, swept, scenario) if swept else []
        axes = (swept[0], swept[1])
    xname, yname = axes
    others = [n for n in swept if n not in axes]
    groups: dict[tuple, list[Mapping[str, object]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[n] for n in others), []).append(row)
    paths = []
    for index, (values, group) in enumerate(sorted(groups.items())):
        if index >= MAX_HEATMAPS:
            break
        xs = np.array(sorted({float(r[xname]) for r in group}))
        ys = np.array(sorted({float(r[yname]) for r in group}))
        z = np.full((ys.size, xs.size), np.nan)
        for r in group:
            z[np.searchsorted(ys, r[yname]), np.searchsorted(xs, r[xname])] = r["drift_rate"]
        fig, ax = plt.subplots(figsize=(7.5, 5.5))
        finite = z[np.isfinite(z)]
        vmax = float(np.abs(finite).max()) if finite.size and np.abs(finite).max() > 0 else 1.0
        mesh = ax.pcolormesh(
            _edges(xs),
            _edges(ys),
            z,
            cmap="RdBu",
            norm=TwoSlopeNorm(vcenter=0.0, vmin=-vmax, vmax=vmax),
            shading="flat",
        )
        fig.colorbar(mesh, ax=ax, label="drift rate of the separation (< 0: attraction)")
        fixed = {n: v for n, v in zip(others, values, strict=True)}
        _draw_band(ax, group[0], fixed, xname, yname, xs, ys, scenario)
        ax.set_xlabel(_LABELS.get(xname, xname))
        ax.set_ylabel(_LABELS.get(yname, yname))
        base = {n: group[0][n] for n in _parameters(scenario) if n not in axes}
        ax.set_title(
            f"{scenario}: drift rate, T = {group[0]['T']:g} s\n"
            + ", ".join(f"{n} = {v:g}" for n, v in base.items()),
            fontsize=9,
        )
        ax.set_xlim(_edges(xs)[0], _edges(xs)[-1])
        ax.set_ylim(_edges(ys)[0], _edges(ys)[-1])
        name = (
            "heatmap.png"
            if not others
            else "heatmap_" + "_".join(f"{n}={v:g}" for n, v in fixed.items()) + ".png"
        )
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        paths.append(out / name)
    return paths


_HELP = {
    "omega": "input frequency omega, rad/s",
    "k": "spring stiffness k of the compliant mass",
    "damping": "damping c of the compliant mass",
    "mu1": "commanded internal mass mu1",
    "mu2": "compliant internal mass mu2 (the mass ratio)",
    "d0": "initial separation d0 (x0 = -d0/2, d0/2)",
    "amplitude": "input amplitude A of xi1 = A cos(omega t)",
}

_LABELS = {
    "omega": r"input frequency $\omega$ (rad/s)",
    "k": "spring stiffness k",
    "damping": "damping c",
    "mu1": r"$\mu_1$",
    "mu2": r"$\mu_2$",
    "d0": "initial separation d0",
    "amplitude": "input amplitude A",
}


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]))


def _band_at(base: Mapping[str, object], changes: Mapping[str, float]) -> tuple[float, float]:
    point = {n: float(base[n]) for n in LINE_HOLD_PARAMETERS}
    point.update(changes)
    config = line_hold_config(point, Numerics())
    return _band(config, point["damping"])


def _draw_band(ax, base, fixed, xname, yname, xs, ys, scenario) -> None:  # noqa: ANN001
    """The analytic attraction band's edges: curves when omega is an axis, else its outline."""
    base = {**base, **fixed}
    label = "analytic attraction band (transfer.attraction_band)"
    if "omega" in (xname, yname):
        other, values = (yname, ys) if xname == "omega" else (xname, xs)
        if other == "amplitude":  # the linear band does not depend on the amplitude
            fine = np.linspace(values[0], values[-1], 2)
        else:
            fine = np.linspace(values.min(), values.max(), 200)
        edges = np.array([_band_at(base, {other: float(v)}) for v in fine])
        for i, style in enumerate(("-", "--")):
            w = edges[:, i]
            x, y = (w, fine) if xname == "omega" else (fine, w)
            ax.plot(x, y, style, color="k", lw=1.2, label=label if i == 0 else None)
        ax.legend(fontsize=7, loc="upper left")
        return
    fx, fy = np.linspace(xs.min(), xs.max(), 80), np.linspace(ys.min(), ys.max(), 80)
    omega = float(base["omega"])
    inside = np.empty((fy.size, fx.size))
    for i, y in enumerate(fy):
        for j, x in enumerate(fx):
            lo, hi = _band_at(base, {xname: float(x), yname: float(y)})
            inside[i, j] = -1.0 if math.isnan(lo) else min(omega - lo, hi - omega)
    if inside.max() > 0 > inside.min():
        ax.contour(fx, fy, inside, levels=[0.0], colors="k", linewidths=1.2)
        ax.plot([], [], "k-", label=label + f" at omega = {omega:g}")
        ax.legend(fontsize=7, loc="upper left")


def _line_plot(rows, out: Path, swept: list[str], scenario: str) -> list[Path]:  # noqa: ANN001
    import matplotlib.pyplot as plt

    name = swept[0]
    rows = sorted(rows, key=lambda r: r[name])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot([r[name] for r in rows], [r["drift_rate"] for r in rows], "o-", ms=3)
    ax.axhline(0.0, color="grey", lw=0.6)
    if name == "omega":
        lo, hi = rows[0]["band_lo"], rows[0]["band_hi"]
        if not math.isnan(lo):
            ax.axvspan(lo, hi, color="tab:blue", alpha=0.15, label="analytic attraction band")
            ax.legend(fontsize=7)
    ax.set_xlabel(_LABELS.get(name, name))
    ax.set_ylabel("drift rate (< 0: attraction)")
    ax.set_title(f"{scenario}: drift rate, T = {rows[0]['T']:g} s", fontsize=9)
    fig.tight_layout()
    path = out / "heatmap.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]


# --------------------------------------------------------------------------- command line


def _client(scheduler: str):  # noqa: ANN202
    try:
        from distributed import Client
    except ImportError as exc:
        raise SystemExit(
            "--scheduler needs dask.distributed: pip install 'coupled-spheres[cluster]'"
        ) from exc
    return Client(scheduler)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m comparisons.sweeps",
        description="Parameter sweeps of MuJoCo rollouts with the fluid plugin: the drift rate "
        "of the separation (negative = attraction) over a grid, as CSV and heatmaps.",
        epilog="Grid values: start:stop:count (linspace), a comma list, or one value. "
        "Example: --omega 2:4:41 --k 20:60:21 --T 30 --out sweeps/line_hold",
    )
    parser.add_argument("--scenario", default="line_hold", choices=sorted(SCENARIOS))
    for name, default in LINE_HOLD_PARAMETERS.items():
        parser.add_argument(
            f"--{name}",
            type=parse_axis,
            default=None,
            metavar="GRID",
            help=f"{_HELP[name]} (default {default:g})",
        )
    parser.add_argument(
        "--T", type=float, default=30.0, help="simulated seconds per point (default %(default)g)"
    )
    parser.add_argument(
        "--timestep", type=float, default=1e-3, help="MuJoCo timestep (default %(default)g)"
    )
    parser.add_argument(
        "--integrator",
        default="euler",
        choices=sorted(builder.INTEGRATORS),
        help="(default %(default)s; rk4's held control biases the drift ~1%%)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("sweeps/line_hold"),
        help="output directory: results.csv, heatmap*.png (default %(default)s)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="mujoco.rollout threads per chunk (default: all CPUs)",
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=40,
        help="points per rollout call / cluster task (default %(default)s)",
    )
    parser.add_argument(
        "--scheduler", default=None, help="dask.distributed scheduler address, e.g. tcp://host:8786"
    )
    parser.add_argument(
        "--axes",
        nargs=2,
        default=None,
        metavar=("X", "Y"),
        help="heatmap axes (default: the first two swept parameters)",
    )
    parser.add_argument(
        "--implementation",
        default="auto",
        choices=("auto", "compiled", "python"),
        help="fluid callback (hydro_plugin.install)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    grid = {n: getattr(args, n) for n in LINE_HOLD_PARAMETERS if getattr(args, n) is not None}
    numerics = Numerics(
        T=args.T,
        timestep=args.timestep,
        integrator=args.integrator,
        implementation=args.implementation,
    )
    client = _client(args.scheduler) if args.scheduler else None
    try:
        result = run_sweep(
            grid,
            args.out,
            scenario=args.scenario,
            numerics=numerics,
            threads=args.threads,
            chunk_size=args.chunk_size,
            executor=client,
            progress=not args.no_progress,
            axes=tuple(args.axes) if args.axes else None,
        )
    finally:
        if client is not None:
            client.close()
    print(
        f"{len(result.rows)} points ({result.computed} computed in {result.wall_s:.1f} s, "
        f"{result.skipped} already in {result.csv}); figures: "
        + (", ".join(str(p) for p in result.figures) or "none")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
