"""Cost and accuracy of the compiled many-body kernel against the degree L (issue 11).

    .venv/bin/python scripts/bench_manybody.py [--degrees 2 4 6 8 10 12] [--out PATH.md]

Equal spheres (R = 1) on a line (N = 3), a square (N = 4) and a cube (N = 8) of side 2.5 and
3.5 radii. For each degree L: microseconds per call of ``kernel.manybody.manybody_terms`` (A and
g), the calls following a smooth path P + sin(k dt) V as the steps of a run do (warm start from
the scratch; dt = 1e-3, entries of V ~ 0.1), the median over repeats; the Gauss-Seidel sweeps
per call; and
the error of A, max |A_L - A_ref| / max |A_ref|, against the kernel at L_ref = 20 (itself checked
against hydro_plugin.exact.multipole in tests/test_manybody_kernel.py). The last columns give the
degree that :func:`kernel.near_field.degree_for_tolerance` picks for 1e-6 and 1e-8.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

from hydro_plugin.kernel import manybody, near_field

NO_REDUCTION = (manybody.SOLVE_TOL, manybody.NO_REDUCTION)  # manybody_terms' last arguments

L_REF = 20


def configuration(n: int, spacing: float) -> np.ndarray:
    """Centres (n, 3): a line (3), a square (4) or a cube (8) of the given side."""
    if n == 3:
        c = [[k * spacing, 0.0, 0.0] for k in range(3)]
    elif n == 4:
        c = [[x, y, 0.0] for x in (0.0, spacing) for y in (0.0, spacing)]
    elif n == 8:
        c = [[x, y, z] for x in (0.0, spacing) for y in (0.0, spacing) for z in (0.0, spacing)]
    else:
        raise ValueError(f"no configuration for N={n} (3, 4 or 8)")
    return np.array(c)


def path(P0: np.ndarray, V: np.ndarray, k: int) -> np.ndarray:
    """The k-th call's centres: an oscillation P0 + sin(k dt) V, dt = 1e-3 (bounded, smooth)."""
    return P0 + math.sin(1e-3 * k) * V


def us_per_call(P0, V, L: int, budget: float, repeats: int) -> tuple[float, float]:
    """Median microseconds per warm call along :func:`path`, and the mean sweeps per call."""
    n = len(P0) // 3
    radii = np.ones(n)
    A, g = np.zeros((3 * n, 3 * n)), np.zeros(3 * n)
    scratch = manybody.manybody_scratch(n, L)
    # compile, tables, cold start
    manybody.manybody_terms(1.0, radii, P0, V, L, A, g, scratch, *NO_REDUCTION)
    t0 = time.perf_counter()
    manybody.manybody_terms(1.0, radii, path(P0, V, 1), V, L, A, g, scratch, *NO_REDUCTION)
    calls = max(3, min(2000, int(budget / max(time.perf_counter() - t0, 1e-7))))
    times, sweeps, k = [], [], 2
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            Pk = path(P0, V, k)
            status = manybody.manybody_terms(1.0, radii, Pk, V, L, A, g, scratch, *NO_REDUCTION)
            if status >= 0:
                raise RuntimeError(f"manybody_terms refused pair {status} at L={L}")
            sweeps.append(scratch[3])
            k += 1
        times.append(1e6 * (time.perf_counter() - t0) / calls)
    return statistics.median(times), float(np.mean(sweeps))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--degrees", type=int, nargs="+", default=[2, 4, 6, 8, 10, 12])
    parser.add_argument("--counts", type=int, nargs="+", default=[3, 4, 8])
    parser.add_argument("--spacings", type=float, nargs="+", default=[2.5, 3.5])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=float, default=0.2, help="seconds per measurement")
    parser.add_argument("--out", type=Path, default=Path("results/bench_manybody.md"))
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    lines = [
        "# Many-body kernel: cost and accuracy against the degree L (scripts/bench_manybody.py)",
        "",
        f"{machine_line()}. One call = A (3N x 3N) and g (3N) of "
        "`kernel.manybody.manybody_terms`, warm (calls along a smooth path); error of A "
        f"relative to its largest entry, against L = {L_REF}.",
        "",
        "| N | spacing / R | L | unknowns N L(L+2) | us per call | sweeps | error of A |",
        "|---|---|---|---|---|---|---|",
    ]
    picks = []
    for n in args.counts:
        for spacing in args.spacings:
            centres = configuration(n, spacing)
            P0 = centres.ravel()
            V = 0.1 * rng.normal(size=3 * n)
            zero = np.zeros(3 * n)
            ref = manybody.evaluate(1.0, np.ones(n), P0, zero, L_REF)[0]
            for L in args.degrees:
                us, sweeps = us_per_call(P0, V, L, args.budget, args.repeats)
                A = manybody.evaluate(1.0, np.ones(n), P0, zero, L)[0]
                err = float(np.abs(A - ref).max() / np.abs(ref).max())
                lines.append(f"| {n} | {spacing:g} | {L} | {n * L * (L + 2)} | {us:.0f} | "
                             f"{sweeps:.1f} | {err:.1e} |")  # fmt: skip
                print(lines[-1], flush=True)
            tols = (1e-6, 1e-8)
            picks.append((n, spacing, [near_field.degree_for_tolerance(centres, np.ones(n), t)
                                       for t in tols]))  # fmt: skip
    lines += ["", "Degree the plugin picks at the configuration (`kernel.near_field."
              "degree_for_tolerance`: the solve above plus each pair's near field, which adds a "
              "few per cent to its cost):", "",
              "| N | spacing / R | tol 1e-6 | tol 1e-8 |", "|---|---|---|---|"]  # fmt: skip
    lines += [f"| {n} | {s:g} | {a} | {b} |" for n, s, (a, b) in picks]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
