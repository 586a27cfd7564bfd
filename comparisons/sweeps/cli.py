"""The command line: ``python -m comparisons.sweeps --omega 2:4:41 --k 20:60:21 --out DIR``.

Exit status 0 when the sweep is complete and every point is ``ok``; 1 when it is complete but
some points are flagged (``invalid``: refused before running, or ``failed``: MuJoCo or the fluid
plugin stopped them; the CSV's ``status`` and ``reason`` columns say which and why, and one line on
stderr counts them); 2 when ``--out`` cannot take this sweep (it holds another sweep, or another
sweep is running into it, or the model cannot be simulated: one line naming the body or
joint, nothing written); 130 when interrupted (Ctrl-C: the rows so far are kept and plotted, and
the same command resumes). Grid values may be negative (``--amplitude -1``, ``--omega -4:-2:3``).

Any model with the fluid: ``--scenario mjcf --model FILE.xml [--drive JOINT] [--pair A B]``
sweeps ``--omega`` and ``--amplitude`` of the drive's input (:mod:`.source`; any joint types).
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from comparisons.sweeps.grid import (
    LINE_HOLD_PARAMETERS,
    SCENARIOS,
    Numerics,
    parameters,
    parse_axis,
)
from comparisons.sweeps.run import SweepInterrupted, run_sweep
from comparisons.sweeps.segments import ENGINES
from comparisons.sweeps.source import PLUGIN_INTEGRATORS, ModelFile
from comparisons.sweeps.store import SweepLocked, SweepMismatch

_HELP = {
    "omega": "input frequency omega, rad/s",
    "k": "spring stiffness k of the compliant mass",
    "damping": "damping c of the compliant mass",
    "mu1": "commanded internal mass mu1",
    "mu2": "compliant internal mass mu2 (the mass ratio)",
    "d0": "initial separation d0 (x0 = -d0/2, d0/2)",
    "amplitude": "input amplitude A of xi1 = A cos(omega t)",
}


def _client(scheduler: str):  # noqa: ANN202
    try:
        from distributed import Client
    except ImportError as exc:
        raise SystemExit(
            "--scheduler needs dask.distributed: pip install 'coupled-spheres[cluster]'"
        ) from exc
    return Client(scheduler)


#: A value that starts with "-" but is a number or grid (argparse would take "-1e-3" or
#: "-4:-2:3" for an option and say "expected one argument").
_NEGATIVE = re.compile(r"^-(\.?\d|inf|nan)", re.IGNORECASE)


def _grid(text: str) -> list[float]:
    """parse_axis for argparse: its message (the forms a grid takes) instead of argparse's
    "invalid value"."""
    try:
        return parse_axis(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"{exc} (a grid is start:stop:count, a comma list, or one value)"
        ) from None


def _join_negative(argv: list[str], options: set[str]) -> list[str]:
    """``["--omega", "-3.2"]`` -> ``["--omega=-3.2"]`` for the options that take a number."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in options and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _flagged_line(rows: Sequence[dict[str, object]], csv: object, scenario: str) -> str:
    counts = Counter(str(r["status"]) for r in rows)
    first = rows[0]
    where = ", ".join(f"{n} {float(first[n]):g}" for n in parameters(scenario))
    return (
        f"warning: {len(rows)} point(s) flagged in {csv} ("
        + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
        + f"; status and reason columns), e.g. {where}: {first['reason']}"
    )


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
            type=_grid,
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
        choices=sorted(PLUGIN_INTEGRATORS),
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
        help="threads per chunk, mujoco.rollout's or Batch's (default: all CPUs)",
    )
    parser.add_argument(
        "--engine",
        default="rollout",
        choices=ENGINES,
        help="what steps a chunk's points: mujoco.rollout or mujoco.batch.Batch, the same rows "
        "(default %(default)s)",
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
        "--model",
        type=Path,
        default=None,
        help="scenario mjcf: the MJCF file (any joints; its timestep and integrator are replaced)",
    )
    parser.add_argument(
        "--drive", default="xi1", help="scenario mjcf: the commanded joint (default %(default)s)"
    )
    parser.add_argument(
        "--pair",
        nargs=2,
        default=None,
        metavar=("A", "B"),
        help="scenario mjcf: the fluid sphere bodies whose separation is measured "
        "(default: the first two)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    argv = list(sys.argv[1:] if argv is None else argv)
    numeric = {f"--{n}" for n in LINE_HOLD_PARAMETERS} | {"--T", "--timestep"}
    args = parser.parse_args(_join_negative(argv, numeric))
    grid = {n: getattr(args, n) for n in LINE_HOLD_PARAMETERS if getattr(args, n) is not None}
    try:
        numerics = Numerics(T=args.T, timestep=args.timestep, integrator=args.integrator)
    except ValueError as exc:
        parser.error(str(exc))
    model = None
    if args.model is not None:
        pair = tuple(args.pair) if args.pair else None
        try:
            model = ModelFile(str(args.model), drive=args.drive, pair=pair)
        except ValueError as exc:
            parser.error(str(exc))
    client = _client(args.scheduler) if args.scheduler else None
    try:
        result = run_sweep(
            grid,
            args.out,
            scenario=args.scenario,
            numerics=numerics,
            threads=args.threads,
            engine=args.engine,
            chunk_size=args.chunk_size,
            executor=client,
            progress=not args.no_progress,
            axes=tuple(args.axes) if args.axes else None,
            model=model,
        )
    except (SweepMismatch, SweepLocked, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyError as exc:  # a missing joint or servo, named in its message
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2
    except SweepInterrupted as exc:
        r = exc.result
        figures = ", ".join(str(p) for p in r.figures) or "none"
        command = shlex.join(["python", "-m", "comparisons.sweeps", *argv])
        print(
            f"interrupted: {len(r.rows)} of {r.total} points are in {r.csv} ({r.computed} new), "
            f"figures: {figures}; run the same command again to compute the rest: {command}",
            file=sys.stderr,
        )
        return 130
    finally:
        if client is not None:
            client.close()
    print(
        f"{len(result.rows)} points ({result.computed} computed in {result.wall_s:.1f} s, "
        f"{result.skipped} already in {result.csv}); figures: "
        + (", ".join(str(p) for p in result.figures) or "none")
    )
    if result.flagged:
        print(_flagged_line(result.flagged, result.csv, args.scenario), file=sys.stderr)
        return 1
    return 0
