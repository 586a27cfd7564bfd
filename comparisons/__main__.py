"""The main job: ``python -m comparisons [--out results] [--scenario NAME ...]``.

Runs the paper's scenarios on MuJoCo with the fluid plugin and on the reference, writes one PNG
per figure, ``report.md`` and ``metrics.json`` to the output directory, and exits with status 1
when a comparison falls outside its stated tolerance or compared nothing (fewer than two samples
after t = 0). A scenario that fails to run (an exception, or its worker process dies) leaves the
others to finish; its traceback goes to stderr, report.md lists it, and the exit status is 3
(whatever the other comparisons gave). The output directory is checked before any work (it must
be a directory that can be written, or be creatable): otherwise one line and exit status 2.
Ctrl-C: exit status 130. Every file is written atomically
(a temporary file in the same folder, then ``os.replace``) and ``report.md`` / ``metrics.json``
are rewritten after each scenario, so a crash or a full disk keeps every finished scenario.
The scenarios run on one worker process per CPU (``--jobs``, :mod:`comparisons.runner`).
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

from comparisons.report import metric_value, write_metrics, write_report  # noqa: E402
from comparisons.runner import ScenarioFailed, default_jobs, run_scenarios  # noqa: E402
from comparisons.scenarios import SCENARIOS  # noqa: E402
from comparisons.scenarios.result import ScenarioResult  # noqa: E402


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
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results"),
        help="output directory (default: results; its report.md and metrics.json are rewritten "
        "with this run's scenarios only)",
    )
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
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="scenarios run at once, each in its own process (default: one per CPU; 1 runs "
        "them one after the other in this process); the results do not depend on it",
    )
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, fn in SCENARIOS.items():
            print(f"{name}: {(fn.__doc__ or '').strip().splitlines()[0]}")
        return 0
    if not 0.0 < args.horizon <= 1.0:
        parser.error(f"--horizon must be in (0, 1], got {args.horizon}")
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    names = args.scenario or list(SCENARIOS)
    problem = unwritable(args.out)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    jobs = args.jobs if args.jobs is not None else default_jobs(len(names))
    try:
        return run(args.out, names, args.horizon, jobs)[0]
    except KeyboardInterrupt:
        print(f"interrupted: the scenarios finished before it are in {args.out}", file=sys.stderr)
        return 130
    except OSError as exc:  # a full disk, the directory removed or made read-only meanwhile
        where = f" {exc.filename}" if exc.filename else ""
        print(
            f"error: writing results failed{where}: {exc.strerror or exc}; the scenarios "
            f"finished before it are in {args.out}",
            file=sys.stderr,
        )
        return 2


def run(out: Path, names: list[str], horizon: float, jobs: int) -> tuple[int, list[ScenarioResult]]:
    """Run `names` at `horizon` on `jobs` processes (comparisons.runner), keeping report.md and
    metrics.json in `out` current after each scenario; print every metric. Returns the exit
    status (3 if a scenario failed to run, else 1 if a comparison failed) and the results of
    the scenarios that ran."""
    start = time.perf_counter()

    def keep(results: list[ScenarioResult], failed: dict[str, str]) -> None:  # on disk now
        write_metrics(results, out / "metrics.json")
        write_report(results, out / "report.md", time.perf_counter() - start, failed)

    try:
        results, crashed = run_scenarios(out, names, horizon, jobs, keep, SCENARIOS), {}
    except ScenarioFailed as failure:
        results, crashed = failure.results, failure.failures
    elapsed = time.perf_counter() - start
    write_report(results, out / "report.md", elapsed, crashed)
    failed = [(r.name, m) for r in results for m in r.metrics.values() if not m.ok]
    for r in results:
        for m in r.metrics.values():
            flag = "ok " if m.ok else "FAIL"
            print(f"[{flag}] {r.name}: {m.description} = {metric_value(m)} (<= {m.tolerance:.3g})")
    for name, text in crashed.items():
        print(f"[FAIL] {name}: failed to run", flush=True)
        print(f"error: scenario {name} failed to run:\n{text.rstrip()}", file=sys.stderr)
    print(f"wrote {out / 'report.md'} and {out / 'metrics.json'} in {elapsed:.0f} s")
    return (3 if crashed else 1 if failed else 0), results


if __name__ == "__main__":
    sys.exit(main())
