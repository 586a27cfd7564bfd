"""The main job: ``python -m comparisons [--out results] [--scenario NAME ...]``.

Runs the paper's scenarios on MuJoCo with the fluid plugin and on the reference, writes one PNG
per figure, ``report.md`` and ``metrics.json`` to the output directory, and exits with status 1
when a comparison falls outside its stated tolerance or compared nothing (fewer than two samples
after t = 0). The output directory is checked before any work (it must be a directory that can be
written, or be creatable): otherwise one line and exit status 2. Every file is written atomically
(a temporary file in the same folder, then ``os.replace``) and ``report.md`` / ``metrics.json``
are rewritten after each scenario, so a crash or a full disk keeps every finished scenario.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from tqdm import tqdm  # noqa: E402

from comparisons.report import metric_value, write_metrics, write_report  # noqa: E402
from comparisons.scenarios import SCENARIOS  # noqa: E402

#: Progress-bar steps per scenario.
PROGRESS_STEPS = 1000


def unwritable(out: Path) -> str | None:
    """Why results cannot be written to `out` (one line), or None; creates `out` if missing."""
    if out.exists() and not out.is_dir():
        return f"--out {out} is not a directory"
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=".write-test.", dir=out)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        return f"cannot write results to --out {out}: {exc.strerror or exc}"
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m comparisons",
        description="Reproduce the paper's scenarios on MuJoCo and compare with the reference.",
    )
    parser.add_argument("--out", type=Path, default=Path("results"), help="output directory")
    parser.add_argument(
        "--scenario",
        action="append",
        choices=sorted(SCENARIOS),
        help="run only this scenario (repeatable); default: all",
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=1.0,
        help="fraction of the paper's simulated time to run (default 1.0; e.g. 0.25 for a "
        "quick look); tolerances do not change; fig5 runs at least 60 s, which its turn from "
        "attraction to repulsion needs",
    )
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, fn in SCENARIOS.items():
            print(f"{name}: {(fn.__doc__ or '').strip().splitlines()[0]}")
        return 0
    if not 0.0 < args.horizon <= 1.0:
        parser.error(f"--horizon must be in (0, 1], got {args.horizon}")
    names = args.scenario or list(SCENARIOS)
    problem = unwritable(args.out)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        return _run(args.out, names, args.horizon)
    except OSError as exc:  # a full disk, the directory removed or made read-only meanwhile
        where = f" {exc.filename}" if exc.filename else ""
        print(
            f"error: writing results failed{where}: {exc.strerror or exc}; the scenarios "
            f"finished before it are in {args.out}",
            file=sys.stderr,
        )
        return 2


def _run(out: Path, names: list[str], horizon: float) -> int:
    start = time.perf_counter()
    results = []
    # The bar counts in whole steps (PROGRESS_STEPS per scenario) and shows a percentage and the
    # finished scenarios: scenarios report fractions, which tqdm would print as float counts.
    bar_format = "{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"
    with tqdm(total=PROGRESS_STEPS * len(names), bar_format=bar_format, dynamic_ncols=True) as bar:
        for index, name in enumerate(names):
            bar.set_description(f"{name} ({index}/{len(names)} done)")
            base = PROGRESS_STEPS * index

            def progress(fraction: float, base: int = base) -> None:
                step = base + int(PROGRESS_STEPS * min(max(fraction, 0.0), 1.0))
                if step > bar.n:
                    bar.update(step - bar.n)

            result = SCENARIOS[name](out, progress, horizon=horizon)
            bar.update(base + PROGRESS_STEPS - bar.n)
            results.append(result)
            # what is finished is on disk: a later crash or full disk keeps it
            write_metrics(results, out / "metrics.json")
            write_report(results, out / "report.md", time.perf_counter() - start)
        bar.set_description(f"{len(names)}/{len(names)} scenarios done")
    elapsed = time.perf_counter() - start
    write_report(results, out / "report.md", elapsed)
    failed = [(r.name, m) for r in results for m in r.metrics.values() if not m.ok]
    for r in results:
        for m in r.metrics.values():
            flag = "ok " if m.ok else "FAIL"
            print(f"[{flag}] {r.name}: {m.description} = {metric_value(m)} (<= {m.tolerance:.3g})")
    print(f"wrote {out / 'report.md'} and {out / 'metrics.json'} in {elapsed:.0f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
