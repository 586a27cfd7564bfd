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

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.special import zeta  # noqa: E402

from hydro_plugin import exact  # noqa: E402
from hydro_plugin.kernel import coefficients  # noqa: E402

SEPARATIONS = (1.0, 1.01, 1.05, 1.1, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0)
CONV_L = (10, 20, 30, 50, 100, 200)


def truncated(variant: int, R1: float, R2: float, d: float) -> np.ndarray:
    """(alpha_1, alpha_2, C_x, beta_1, beta_2, C_y) of the kernel's variant (rho = 1)."""
    v = coefficients.pair_blocks(1.0, R1, R2, d, variant)
    return np.array([v[0] + v[3], v[1] + v[4], v[2] + v[5], v[0], v[1], v[2]])


def interpolated(R1: float, R2: float, d: float) -> np.ndarray:
    v = exact.exact_pair_blocks(1.0, R1, R2, d)
    return np.array([v[0] + v[3], v[1] + v[4], v[2] + v[5], v[0], v[1], v[2]])


def coefficient_rows(R1: float, R2: float) -> tuple[list[str], float]:
    """Markdown rows over SEPARATIONS and the interpolant's worst relative deviation."""
    unit = 4.0 / 3.0 * math.pi * R1**3
    rows, worst = [], 0.0
    for s in SEPARATIONS:
        d = s * (R1 + R2)
        ex = exact.pair_coefficients(1.0, R1, R2, d).values()
        worst = max(worst, float(np.max(np.abs(interpolated(R1, R2, d) / ex - 1))))
        pa = truncated(coefficients.PAPER, R1, R2, d)
        la = truncated(coefficients.LAMB, R1, R2, d)
        c = [0.5 + x / unit for x in (pa[0], la[0], ex[0])]
        cc = [x / unit for x in (pa[2], ex[2])]
        t = [0.5 + x / unit for x in (pa[3], la[3], ex[3])]
        tc = [x / unit for x in (pa[5], ex[5])]
        extra = ""
        if R1 != R2:
            c2 = [0.5 * (R2 / R1) ** 3 + x / unit for x in (la[1], ex[1])]
            extra = " {:.5f} | {:.5f} |".format(*c2)
        rows.append(
            f"| {d / R1:.3f} | {c[0]:.5f} | {c[1]:.5f} | {c[2]:.5f} | {cc[0]:.5f} | {cc[1]:.5f} "
            f"| {t[0]:.5f} | {t[1]:.5f} | {t[2]:.5f} | {tc[0]:.5f} | {tc[1]:.5f} |{extra}"
        )
    return rows, worst


def header(unequal: bool) -> list[str]:
    cols = ("d/R1 | Cs along paper | lamb | exact | Cc along paper/lamb | exact | Cs across paper "
            "| lamb | exact | Cc across paper/lamb | exact")  # fmt: skip
    if unequal:
        cols += " | Cs2 along lamb | exact"
    n = cols.count("|") + 1
    return [f"| {cols} |", "|" + "---:|" * n]


def timed(f, repeats: int = 3):
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def plot(path: Path) -> None:
    """Equal spheres: the four coefficients (top two rows) and what the truncation misses of
    the configuration-dependent parts (bottom row, |truncated / exact - 1|)."""
    s = np.concatenate([np.geomspace(1.0 + 1e-4, 1.05, 40), np.linspace(1.05, 4.0, 120)[1:]])
    d = 2.0 * s
    unit = 4.0 / 3.0 * math.pi
    ex = np.array([interpolated(1.0, 1.0, x) for x in d]) / unit
    pa = np.array([truncated(coefficients.PAPER, 1.0, 1.0, x) for x in d]) / unit
    la = np.array([truncated(coefficients.LAMB, 1.0, 1.0, x) for x in d]) / unit
    fig, axes = plt.subplots(3, 2, figsize=(10, 10), sharex=True)
    panels = [(0, 0.5, "Cs along (rho V, isolated 1/2 included)"), (2, 0.0, "Cc along"),
              (3, 0.5, "Cs across"), (5, 0.0, "Cc across")]  # fmt: skip
    for ax, (k, iso, title) in zip(axes[:2].ravel(), panels, strict=True):
        ax.plot(d, iso + ex[:, k], "k-", label="exact")
        ax.plot(d, iso + pa[:, k], "C0--", label="paper" if k == 3 else "paper = lamb")
        if k == 3:
            ax.plot(d, iso + la[:, k], "C1:", label="lamb")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend()
    for ax, ks, title in ((axes[2, 0], (0, 2), "along"), (axes[2, 1], (3, 5), "across")):
        for k, name in zip(ks, ("self excess", "coupling"), strict=True):
            ax.semilogy(d, np.abs(pa[:, k] / ex[:, k] - 1), "C0-" if k in (0, 3) else "C2-",
                        label=f"paper, {name}")  # fmt: skip
            if k == 3:
                ax.semilogy(d, np.abs(la[:, k] / ex[:, k] - 1), "C1:", label="lamb, self excess")
        ax.set_title(f"relative error of the truncated series, {title}")
        ax.set_xlabel("d / R (equal spheres; contact at 2)")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.suptitle("Two equal spheres: truncated series (paper Eqs. 3, 9; Lamb) against exact")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
            ref = exact.coaxial._excess_at(400, 1.0, q, s * (1 + q))
            errs = [np.max(np.abs(exact.coaxial._excess_at(L, 1.0, q, s * (1 + q)) / ref - 1))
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
