"""Running a sweep: the points not yet in the output directory, chunk by chunk, locally or on an
executor, rows written as chunks finish; heatmaps of what exists at the end.

``executor``: any ``concurrent.futures.Executor`` or a ``distributed.Client`` (the command line's
``--scheduler tcp://host:8786`` makes one); each chunk becomes a task that returns its rows,
written on the submitting machine as they come back, so resuming works the same way. Results are
identical to a local run (the same chunks, the same deterministic computation).

A KeyboardInterrupt stops the sweep cleanly: pending tasks are cancelled, the rows written so far
stay, the heatmaps are drawn from them, and :class:`SweepInterrupted` (a KeyboardInterrupt that
carries the :class:`SweepResult`) is raised; running the same sweep again computes the rest.

Points that cannot be simulated (:func:`~.grid.invalid_reason`) are written first, as rows with
status ``invalid`` and their reason; the others run. Points MuJoCo or the fluid plugin stopped
get status ``failed`` (:mod:`.chunk`). Both count as done: a rerun does not repeat them. The
output directory's ``sweep.lock`` is held for the whole run (:func:`~.store.locked`).
"""

from __future__ import annotations

import itertools
import sys
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparisons.sweeps.chunk import INVALID, OK, clear_models, flagged_row, run_chunk
from comparisons.sweeps.grid import Numerics, invalid_reason, key, model_key, points
from comparisons.sweeps.plots import heatmaps
from comparisons.sweeps.segments import check_engine
from comparisons.sweeps.source import ModelFile
from comparisons.sweeps.store import (
    Writer,
    claim,
    columns,
    identity,
    load_rows,
    locked,
    repair,
)


@dataclass
class SweepResult:
    """The rows of the requested grid (in grid order), how many were computed now, the files.

    ``total``: the number of points in the grid; ``interrupted``: whether the run was stopped
    before computing all of them.
    """

    rows: list[dict[str, object]]
    computed: int
    skipped: int
    wall_s: float
    csv: Path | None = None
    figures: list[Path] = field(default_factory=list)
    total: int = 0
    interrupted: bool = False

    def column(self, name: str) -> np.ndarray:
        return np.array([row[name] for row in self.rows])

    @property
    def flagged(self) -> list[dict[str, object]]:
        """The rows whose status is not ``ok`` (``invalid`` or ``failed``, with a reason)."""
        return [row for row in self.rows if row.get("status") != OK]


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by KeyboardInterrupt after writing its rows and heatmaps (``.result``)."""

    def __init__(self, result: SweepResult) -> None:
        super().__init__(f"sweep interrupted after {len(result.rows)} of {result.total} points")
        self.result = result


def _chunks(todo: list[dict[str, float]], chunk_size: int) -> list[list[dict[str, float]]]:
    todo = sorted(todo, key=lambda p: (model_key(p), p["amplitude"], p["omega"]))
    return [todo[i : i + chunk_size] for i in range(0, len(todo), chunk_size)]


def _is_dask(executor: object) -> bool:
    return type(executor).__module__.split(".")[0] == "distributed"


def _execute(  # noqa: PLR0913
    chunks: list[list[dict[str, float]]],
    numerics: Numerics,
    threads: int | None,
    engine: str,
    scenario: str,
    executor: object | None,
    source: ModelFile | None = None,
) -> Iterable[list[dict[str, object]]]:
    """Rows of each chunk, as chunks finish."""
    if executor is None:
        try:
            for chunk in chunks:
                yield run_chunk(chunk, numerics, threads, scenario, source, engine)
        finally:
            clear_models()  # keep no models alive in the caller's process
        return
    futures = [
        executor.submit(run_chunk, chunk, numerics, threads, scenario, source, engine)
        for chunk in chunks
    ]
    if _is_dask(executor):
        from distributed import as_completed
    else:
        from concurrent.futures import as_completed
    try:
        for future in as_completed(futures):
            yield future.result()
    except BaseException:
        if _is_dask(executor):
            executor.cancel(futures)
        else:
            for future in futures:
                future.cancel()
        raise


def _split(
    todo: list[dict[str, float]], numerics: Numerics, scenario: str, source: ModelFile | None
) -> tuple[list[dict[str, object]], list[dict[str, float]]]:
    """(rows of the points refused before running, the points to run)."""
    refused, valid = [], []
    for p in todo:
        reason = invalid_reason(p, numerics, scenario, source)
        if reason is None:
            valid.append(p)
        else:
            refused.append(flagged_row(p, numerics, scenario, INVALID, reason))
    return refused, valid


def run_sweep(
    grid: Mapping[str, Sequence[float]] | None = None,
    out: Path | str | None = None,
    *,
    scenario: str = "line_hold",
    numerics: Numerics = Numerics(),  # noqa: B008 (frozen)
    threads: int | None = None,
    engine: str = "rollout",
    chunk_size: int = 40,
    executor: object | None = None,
    progress: bool = True,
    axes: tuple[str, str] | None = None,
    limit: int | None = None,
    model: ModelFile | str | Path | None = None,
) -> SweepResult:
    """Run the grid (values per parameter name; the others at their defaults).

    `model`: the ``mjcf`` scenario's model file (a path, or a :class:`~.source.ModelFile` that
    also names the drive joint and the measured pair); any joint types. Its model-level problems
    (a bad fluid declaration, spheres overlapping at the start, a missing drive) raise before
    anything is written, naming the body or joint.

    With `out`, rows go to ``out/results.csv`` as chunks finish, points already there are skipped
    and heatmaps are drawn (``axes``: the two parameters on x and y, default the first two
    swept); `out` must be new or hold this same sweep (else :class:`~.store.SweepMismatch`), and
    no other sweep may be running into it (else :class:`~.store.SweepLocked`, raised at once).
    `threads`: MuJoCo rollout threads per chunk (default: all CPUs). `engine`: what steps a
    chunk's points, ``"rollout"`` (``mujoco.rollout``) or ``"batch"`` (``mujoco.batch.Batch``),
    the same rows (:mod:`.segments`). `executor`: a
    ``concurrent.futures`` executor or ``distributed.Client`` to run the chunks on. `limit`:
    compute at most this many new points (then stop, as an interrupted run would). Ctrl-C raises
    :class:`SweepInterrupted` once the rows so far are written and plotted. Every row has a
    ``status`` (``ok``, ``invalid``, ``failed``) and a ``reason``; ``result.flagged`` lists the
    rows that are not ``ok``.
    """
    if chunk_size < 1:
        raise ValueError("chunk_size must be >= 1")
    check_engine(engine)
    points(scenario, grid)  # unknown parameters raise before anything is written
    source = _source(scenario, model, numerics)
    args = (
        scenario, numerics, threads, engine, chunk_size, executor, progress, axes, limit, source
    )  # fmt: skip
    if out is None:
        return _run(grid, None, *args)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with locked(out):
        return _run(grid, out, *args)


def _source(
    scenario: str, model: ModelFile | str | Path | None, numerics: Numerics
) -> ModelFile | None:
    """The mjcf scenario's checked model file (None for line_hold, which builds its own)."""
    if scenario != "mjcf":
        if model is not None:
            raise ValueError(f"scenario {scenario} builds its own models; model= is for mjcf")
        return None
    if model is None:
        raise ValueError("the mjcf scenario needs a model file (model=PATH, --model FILE)")
    source = model if isinstance(model, ModelFile) else ModelFile(str(model))
    with warnings.catch_warnings(record=True) as caught:  # the plugin warns at init what
        warnings.simplefilter("always")  # compiling then refuses: say it once, as the error
        source.check(source.load(numerics.timestep, numerics.integrator))
    for w in caught:  # the model is good: its warnings stand
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    return source


def _run(  # noqa: PLR0913
    grid: Mapping[str, Sequence[float]] | None,
    out: Path | None,
    scenario: str,
    numerics: Numerics,
    threads: int | None,
    engine: str,
    chunk_size: int,
    executor: object | None,
    progress: bool,
    axes: tuple[str, str] | None,
    limit: int | None,
    source: ModelFile | None,
) -> SweepResult:
    grid_points = points(scenario, grid)
    header = columns(scenario)
    done: dict[tuple, dict[str, object]] = {}
    csv_path = None
    if out is not None:
        csv_path = out / "results.csv"
        claim(out, identity(scenario, grid, numerics, source), load_rows(csv_path))
        repair(csv_path, header)
        for row in load_rows(csv_path):
            done[key(row, numerics, scenario)] = row
    wanted = {}
    for p in grid_points:
        wanted.setdefault(key(p, numerics, scenario), p)
    todo = [p for k, p in wanted.items() if k not in done]
    skipped = len(wanted) - len(todo)
    if limit is not None:
        todo = todo[: max(0, limit)]
    refused, todo = _split(todo, numerics, scenario, source)
    writer = Writer(csv_path, header) if csv_path is not None else None
    bar = None
    if progress and (todo or refused):
        from tqdm import tqdm

        bar = tqdm(total=len(todo) + len(refused), unit="pt", desc=scenario, file=sys.stderr)
    start = time.perf_counter()
    computed = 0
    interrupted = False
    try:
        chunks = _chunks(todo, chunk_size)
        batches = itertools.chain(
            [refused] if refused else [],
            _execute(chunks, numerics, threads, engine, scenario, executor, source),
        )
        for rows in batches:
            if writer is not None:
                writer.write(rows)
            for row in rows:
                done[key(row, numerics, scenario)] = row
            computed += len(rows)
            if bar is not None:
                bar.update(len(rows))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()
    rows = [done[k] for k in wanted if k in done]
    result = SweepResult(
        rows=rows,
        computed=computed,
        skipped=skipped,
        wall_s=time.perf_counter() - start,
        csv=csv_path,
        total=len(wanted),
        interrupted=interrupted,
    )
    if out is not None and rows:
        result.figures = heatmaps(rows, out, scenario=scenario, grid=grid, axes=axes)
    if interrupted:
        raise SweepInterrupted(result)
    return result
