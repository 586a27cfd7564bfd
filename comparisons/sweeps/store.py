"""The sweep's files: ``results.csv`` (rows appended as chunks finish) and ``sweep.json``.

``results.csv`` holds one row per finished point (parameters, ``T``, ``timestep``,
``integrator``, the measurements of :mod:`.measure` and ``wall_s``: the wall time of the point's
chunk divided by its number of points). Rows are appended and flushed as chunks finish, so an
interrupted sweep loses only its running chunks; a rerun reads the file and computes only the
points not in it (a truncated last line is dropped).

``sweep.json`` names the sweep an output directory holds: its scenario, every parameter's values
and its numerics. An output directory holds one sweep: running a different grid or other numerics
into it raises :class:`SweepMismatch` before anything is written (the same grid in another order
is the same sweep).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from comparisons.sweeps.grid import NUMERICS, Numerics, parameters
from comparisons.sweeps.measure import MEASURED

MANIFEST = "sweep.json"


class SweepMismatch(ValueError):
    """The output directory holds another sweep (a different grid or other numerics)."""


def columns(scenario: str) -> list[str]:
    """The CSV header of `scenario`."""
    return [*parameters(scenario), *NUMERICS, *MEASURED, "wall_s"]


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
        raise ValueError(f"{path} has columns {header}, expected {columns}: use another --out")


class Writer:
    """Appends rows to the CSV, flushed and synced after each chunk."""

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


def identity(
    scenario: str, grid: Mapping[str, Sequence[float]] | None, numerics: Numerics
) -> dict[str, object]:
    """What makes a sweep: its scenario, every parameter's sorted values, its numerics."""
    grid = dict(grid or {})
    return {
        "scenario": scenario,
        "grid": {
            name: sorted({float(v) for v in grid.get(name, [default])})
            for name, default in parameters(scenario).items()
        },
        "numerics": {name: getattr(numerics, name) for name in NUMERICS},
    }


def _describe(sweep: Mapping[str, object]) -> str:
    grid = ", ".join(
        f"{name} {values[0]:g}" if len(values) == 1 else f"{name} {len(values)} values"
        for name, values in sweep["grid"].items()
    )
    numerics = ", ".join(
        f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in sweep["numerics"].items()
    )
    return f"{sweep['scenario']}: {grid}; {numerics}"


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
    return all(float(row[n]) in values for n, values in grid.items()) and all(
        row[n] == value for n, value in numerics.items()
    )
