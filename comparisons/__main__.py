"""The main job: ``python -m comparisons [--out results] [--scenario NAME ...]``.

Runs the paper's scenarios on MuJoCo with the fluid plugin and on the reference, writes one PNG
per figure, ``report.md`` and ``metrics.json`` to the output directory, and exits with status 1
when a comparison falls outside its stated tolerance.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from tqdm import tqdm  # noqa: E402

from comparisons.report import write_metrics, write_report  # noqa: E402
from comparisons.scenarios import SCENARIOS  # noqa: E402

#: Progress-bar steps per scenario.
PROGRESS_STEPS = 1000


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
        "quick look); tolerances do not change",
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
    args.out.mkdir(parents=True, exist_ok=True)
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

            result = SCENARIOS[name](args.out, progress, horizon=args.horizon)
            bar.update(base + PROGRESS_STEPS - bar.n)
            results.append(result)
        bar.set_description(f"{len(names)}/{len(names)} scenarios done")
    elapsed = time.perf_counter() - start
    write_metrics(results, args.out / "metrics.json")
    write_report(results, args.out / "report.md", elapsed)
    failed = [(r.name, m) for r in results for m in r.metrics.values() if not m.ok]
    for r in results:
        for m in r.metrics.values():
            flag = "ok " if m.ok else "FAIL"
            print(f"[{flag}] {r.name}: {m.description} = {m.value:.3g} (<= {m.tolerance:.3g})")
    print(f"wrote {args.out / 'report.md'} and {args.out / 'metrics.json'} in {elapsed:.0f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
