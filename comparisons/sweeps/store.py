"""The sweep's files: ``results.csv`` (rows appended as chunks finish) and ``sweep.json``.

``results.csv`` holds one row per finished point (parameters, ``T``, ``timestep``,
``integrator``, the measurements of :mod:`.measure`, ``wall_s``: the wall time of the point's
chunk divided by its number of simulated points, ``status`` and ``reason``: ``ok``, or
``invalid`` / ``failed`` with one line saying why and no measurements). Rows are appended and
flushed as chunks finish, so an interrupted sweep loses only its running chunks; a rerun reads the
file and computes only the points not in it (a truncated last line is dropped).

``sweep.lock`` is locked (``fcntl.flock``, exclusive) for the whole run of a sweep: a second sweep
into the same directory is refused (:class:`SweepLocked`) instead of computing the same points
again. The kernel drops the lock when its process ends, ``kill -9`` included.

``sweep.json`` names the sweep an output directory holds: its scenario, every parameter's values
and its numerics. An output directory holds one sweep: running a different grid or other numerics
into it raises :class:`SweepMismatch` before anything is written (the same grid in another order
is the same sweep).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

from comparisons.sweeps.grid import NUMERICS, Numerics, parameters
from comparisons.sweeps.measure import MEASURED
from comparisons.sweeps.source import ModelFile

MANIFEST = "sweep.json"
LOCK = "sweep.lock"
#: CSV columns read as text (the others are floats, empty = NaN).
TEXT_COLUMNS = ("integrator", "status", "reason")


class SweepMismatch(ValueError):
    """The output directory holds another sweep (a different grid or other numerics)."""


class SweepLocked(RuntimeError):
    """Another sweep is running into the same output directory (it holds ``sweep.lock``)."""


def columns(scenario: str) -> list[str]:
    """The CSV header of `scenario`."""
    return [*parameters(scenario), *NUMERICS, *MEASURED, "wall_s", "status", "reason"]


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out/sweep.lock`` (exclusive ``flock``) for the block, or raise :class:`SweepLocked`
    at once if another process (or another open of it) holds it."""
    path = out / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "another process"
            raise SweepLocked(
                f"{out} is in use by another sweep (pid {holder}, lock {path}): wait for it to "
                "finish, or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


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
            if name in TEXT_COLUMNS:
                row[name] = value or ""
            else:
                row[name] = math.nan if value in ("", None) else float(value)
        rows.append(row)
    return rows


def repair(path: Path, columns: list[str]) -> None:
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
        missing = [c for c in columns if c not in header]
        raise SweepMismatch(
            f"{path} has other columns than this version writes"
            + (f" (no {', '.join(missing)}: written before rows had a status)" if missing else "")
            + ": use another --out"
        )


class Writer:
    """Appends rows to the CSV (quoted where a reason needs it), flushed and synced after each
    chunk."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.columns = columns
        self.file = path.open("a", newline="")
        self.csv = csv.writer(self.file, lineterminator="\n")

    def write(self, rows: Iterable[Mapping[str, object]]) -> None:
        for row in rows:
            self.csv.writerow([_format(row[c]) for c in self.columns])
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.file.close()


def identity(
    scenario: str,
    grid: Mapping[str, Sequence[float]] | None,
    numerics: Numerics,
    source: ModelFile | None = None,
) -> dict[str, object]:
    """What makes a sweep: its scenario, every parameter's sorted values, its numerics, and for
    the mjcf scenario its model file (path, content hash, drive, pair)."""
    grid = dict(grid or {})
    model = {} if source is None else {"model": source.identity()}
    return {
        **model,
        "scenario": scenario,
        "grid": {
            name: _values(grid.get(name, [default]))
            for name, default in parameters(scenario).items()
        },
        "numerics": {name: getattr(numerics, name) for name in NUMERICS},
    }


def _values(values: Iterable[object]) -> list[object]:
    """Sorted distinct values; NaN as the string "nan", last (NaN != NaN would never match)."""
    floats = {float(v) for v in values if not (isinstance(v, str) and v == "nan")}
    finite = sorted(v for v in floats if not math.isnan(v))
    has_nan = len(finite) < len(floats) or any(isinstance(v, str) for v in values)
    return finite + (["nan"] if has_nan else [])


def _describe(sweep: Mapping[str, object]) -> str:
    grid = ", ".join(
        f"{name} {float(values[0]):g}" if len(values) == 1 else f"{name} {len(values)} values"
        for name, values in sweep["grid"].items()
    )
    numerics = ", ".join(
        f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in sweep["numerics"].items()
    )
    model = f" of {sweep['model']['path']}" if "model" in sweep else ""
    return f"{sweep['scenario']}{model}: {grid}; {numerics}"


def claim(out: Path, sweep: dict[str, object], rows: Sequence[Mapping[str, object]]) -> None:
    """Record `sweep` as the one `out` holds, or raise :class:`SweepMismatch` if it holds another.

    Without a manifest (a directory written before there was one) the rows decide: each must be
    a point of `sweep`.
    """
    path = out / MANIFEST
    if path.exists():
        recorded = json.loads(path.read_text())
        numerics = Numerics(**{k: recorded["numerics"][k] for k in NUMERICS})
        held = identity(recorded["scenario"], recorded["grid"], numerics)
        if "model" in recorded:
            held = {"model": recorded["model"], **held}
        if held != sweep:
            raise SweepMismatch(
                f"{out} holds another sweep ({_describe(held)}), not this one "
                f"({_describe(sweep)}): use another --out, or rerun that sweep's own command to "
                "resume it"
            )
    elif not all(_within(row, sweep) for row in rows):
        raise SweepMismatch(
            f"{out} holds rows that are not points of this sweep ({_describe(sweep)}): use "
            "another --out"
        )
    path.write_text(json.dumps(sweep, indent=2) + "\n")


def _within(row: Mapping[str, object], sweep: Mapping[str, object]) -> bool:
    grid, numerics = sweep["grid"], sweep["numerics"]
    return all(_values([row[n]])[0] in values for n, values in grid.items()) and all(
        row[n] == value for n, value in numerics.items()
    )
