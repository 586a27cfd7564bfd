"""Tables and a plot of the paper's and Lamb's coefficients against the exact ones.

Used by the main job's ``exact_coefficients`` scenario and by ``scripts/exact_coefficients.py``
(which adds the convergence and cost sections). Cs and Cc are in units of rho x (the volume of
sphere 1), Cs including the isolated 1/2; paper: Eqs. 3 and 9; lamb: 1/4 of the self excess
across the line of centres; exact: hydro_plugin.exact (direct solves, held at contact).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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
