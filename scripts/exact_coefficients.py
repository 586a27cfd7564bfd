"""What the paper's truncation costs: paper and lamb against exact two-sphere coefficients.

    .venv/bin/python scripts/exact_coefficients.py --out results/exact

Writes ``exact_coefficients.md`` (tables) and ``exact_coefficients.png`` (plot) into --out:

1. equal spheres (R = 1), over separation d/(2R): Cs and Cc along and across the line of centres
   in units of rho x (sphere volume), Cs including the isolated 1/2; paper (Eqs. 3, 9), lamb
   (Lamb's 1/4 transverse self term) and exact (hydro_plugin.exact, direct solve), with the
   tabulated interpolant's largest relative deviation from the direct solve;
2. the same for radii 1 and 0.5 (units rho x the volume of sphere 1);
3. contact against the zeta(3) closed forms, with the extrapolation's error estimate;
4. convergence in L of the coaxial solver at d/(R1+R2) = 1.25, 1.01 and contact;
5. three spheres on a line at spacing 2.5 R (screening of the outer coupling);
6. the cost of one solve: N = 2 (coaxial, and the general solver) and N = 8 (a cube of side
   2.5 R), with the degree L reached.

Runs in a few seconds (the tables for the two radius ratios are built on the way).
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np
from scipy.special import zeta

from comparisons.coefficient_table import CONV_L, coefficient_rows, header, plot, timed
from hydro_plugin import exact


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for the .md and .png")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    lines = ["# Exact two-sphere coefficients against the truncated series", ""]
    lines += [f"`python scripts/exact_coefficients.py --out {args.out}` on {platform.node()} "
              f"({platform.processor() or platform.machine()}).", ""]  # fmt: skip
    lines += ["Units rho x (volume of sphere 1); Cs includes the isolated 1/2. paper: Eqs. 3 and 9"
              " (the same self excess across as along); lamb: 1/4 of it across; both couple with "
              "-N_x along and N_x/2 across. exact: `hydro_plugin.exact` (direct solve; held at "
              "contact).", ""]  # fmt: skip
    for R1, R2 in ((1.0, 1.0), (1.0, 0.5)):
        rows, worst = coefficient_rows(R1, R2)
        lines += [f"## R1 = {R1}, R2 = {R2}", ""] + header(R1 != R2) + rows
        lines += ["", f"Interpolant (`exact_pair_blocks`) against the direct solve on these rows: "
                  f"largest relative deviation {worst:.1e}.", ""]  # fmt: skip
    z3 = float(zeta(3))
    c = exact.contact_excess(1.0, 1.0)
    unit = 4.0 / 3.0 * math.pi
    Cs, Cc = 0.5 + c.alpha_1 / unit, c.C_x / unit
    lines += ["## Contact, equal spheres, against the closed forms", "",
              "| | exact | closed form | difference |", "|---|---:|---:|---:|",
              f"| Cs + Cc | {Cs + Cc:.12f} | {9 / 8 * z3 - 1:.12f} | {Cs + Cc - (9/8*z3-1):.1e} |",
              f"| Cs - Cc | {Cs - Cc:.12f} | {1.5 * z3 - 1:.12f} | {Cs - Cc - (1.5*z3-1):.1e} |",
              "", f"Cs = {Cs:.6f}, Cc = {Cc:.6f}; across: Cs = {0.5 + c.beta_1 / unit:.6f}, "
              f"Cc = {c.C_y / unit:.6f}. Extrapolation in L up to {c.L}; its error estimate "
              f"{c.error:.1e} (relative to the far-field sizes).", ""]  # fmt: skip
    lines += ["## Convergence in L (coaxial solver)", "",
              "Largest change of the six excess entries against L = 400, relative to each entry "
              "(at contact the squeeze mode converges algebraically and L = 400 is itself off by "
              "about 1e-4: hence the extrapolation in L of the contact section).", "",
              "| R2/R1 | d/(R1+R2) | " + " | ".join(f"L = {L}" for L in CONV_L) + " |",
              "|---:|---:|" + "---:|" * len(CONV_L)]  # fmt: skip
    for q in (1.0, 0.5):
        for s in (1.25, 1.01, 1.0):
            ref = exact.coaxial.excess_at(400, 1.0, q, s * (1 + q))
            errs = [np.max(np.abs(exact.coaxial.excess_at(L, 1.0, q, s * (1 + q)) / ref - 1))
                    for L in CONV_L]  # fmt: skip
            lines.append(f"| {q} | {s} | " + " | ".join(f"{e:.1e}" for e in errs) + " |")
    lines.append("")
    line3 = np.array([[0.0, 0, 0], [2.5, 0, 0], [5.0, 0, 0]])
    A3 = exact.added_mass(line3, np.ones(3), tol=1e-10).A / unit
    pair = exact.pair_excess(1.0, 1.0, 5.0).C_x / unit
    lines += ["## Three equal spheres on a line, spacing 2.5 R", "",
              f"Outer coupling along the line: {A3[0, 6]:.6f} (pairwise exact {pair:.6f}, paper "
              f"-0.012): {100 * (1 - A3[0, 6] / pair):.1f} % smaller in magnitude. Across: "
              f"{A3[1, 7]:.6f} (pairwise {exact.pair_excess(1.0, 1.0, 5.0).C_y / unit:.6f}).",
              ""]  # fmt: skip
    t2, p2 = timed(lambda: exact.pair_excess(1.0, 1.0, 2.5, tol=1e-10))
    pair_centres = np.array([[0.0, 0, 0], [1.5, 1.5, 1.0]])
    t2g, s2 = timed(lambda: exact.added_mass(pair_centres, np.ones(2), tol=1e-8))
    cube = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float) * 2.5
    t8, s8 = timed(lambda: exact.added_mass(cube, np.ones(8), tol=1e-6), repeats=1)
    t8b, s8b = timed(lambda: exact.added_mass(cube, np.ones(8), tol=1e-8), repeats=1)
    lines += ["## Cost of one solve (wall time, fastest of 3; adaptive L including its check)", "",
              "| case | tolerance | L | seconds |", "|---|---:|---:|---:|",
              f"| N = 2, coaxial, d = 2.5 R | 1e-10 | {p2.L} | {t2:.4f} |",
              f"| N = 2, general solver, d = 2.35 R | 1e-8 | {s2.L} | {t2g:.3f} |",
              f"| N = 8, cube of side 2.5 R | 1e-6 | {s8.L} | {t8:.3f} |",
              f"| N = 8, cube of side 2.5 R | 1e-8 | {s8b.L} | {t8b:.3f} |", ""]  # fmt: skip
    plot(args.out / "exact_coefficients.png")
    lines += ["![coefficients](exact_coefficients.png)", "",
              f"Total run time {time.perf_counter() - t_start:.1f} s."]  # fmt: skip
    text = "\n".join(lines) + "\n"
    (args.out / "exact_coefficients.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
