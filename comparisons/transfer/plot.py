"""Bode plots in the style of the paper's Figs. 3, 4 and 7."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from comparisons.transfer.analytic import analytic_transfer
from comparisons.transfer.bode import bode
from comparisons.transfer.linearisation import mujoco_transfer
from mjcf.builder import SystemConfig


@dataclass(frozen=True)
class BodeCurve:
    """One curve of a Bode plot: frequencies (rad/s), magnitude (absolute), phase (rad), style."""

    label: str
    w: np.ndarray
    mag: np.ndarray
    phase: np.ndarray
    style: Mapping[str, object] = field(default_factory=dict)

    @classmethod
    def of(cls, label: str, tf, w, **style: object) -> BodeCurve:
        """The curve of transfer function `tf` at `w`."""
        w = np.asarray(w, dtype=float)
        mag, phase = bode(tf, w)
        return cls(label, w, mag, phase, dict(style))


def paper_curves(config: SystemConfig, w=None, damping: float | None = None) -> list[BodeCurve]:
    """MuJoCo (solid) and analytic (dashed) curves of `config`, as in Figs. 3, 4, 7."""
    w = np.geomspace(0.1, 10.0, 2001) if w is None else np.asarray(w, dtype=float)
    return [
        BodeCurve.of("MuJoCo", mujoco_transfer(config, damping), w, color="C0", linestyle="-"),
        BodeCurve.of(
            "analytic (reference)",
            analytic_transfer(config, damping),
            w,
            color="C1",
            linestyle="--",
        ),
    ]


def plot_bode(
    ax_mag,
    ax_phase,
    curves: Iterable[BodeCurve],
    band: tuple[float, float] | None = None,
) -> None:
    """Draw magnitude (absolute, log-x) and phase (rad, log-x) of `curves`, shading `band`.

    In the style of Figs. 3, 4 and 7: pass :func:`paper_curves` (MuJoCo solid, analytic dashed)
    and :func:`attraction_band`. The quarter-period lines ``phase = +-pi/2`` are dotted. An
    undamped pole makes ``|H|`` unbounded; the magnitude axis is clipped to the 98th percentile
    of the curves (times 1.5) when the maximum exceeds three times that, and the largest value
    is written on the axes.
    """
    curves = list(curves)
    mags = np.concatenate([c.mag[np.isfinite(c.mag)] for c in curves]) if curves else np.ones(1)
    phases = np.concatenate([c.phase for c in curves]) if curves else np.zeros(1)
    for c in curves:
        ax_mag.plot(c.w, c.mag, label=c.label, **c.style)
        ax_phase.plot(c.w, c.phase, label=c.label, **c.style)
    for ax in (ax_mag, ax_phase):
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
        if band is not None:
            label = "attraction band" if ax is ax_mag else None
            ax.axvspan(*band, color="0.88", zorder=0, label=label)
    top = float(np.percentile(mags, 98)) * 1.5
    if mags.size and mags.max() > 3.0 * top > 0:  # (a peak within 3 x of it is shown whole)
        ax_mag.set_ylim(0.0, top)
        ax_mag.annotate(f"largest value {mags.max():.3g}, off the axis", xy=(0.99, 0.97),
                        xycoords="axes fraction", ha="right", va="top", fontsize="x-small",
                        color="0.3")  # fmt: skip
    else:
        ax_mag.set_ylim(bottom=0.0)
    for y in (-math.pi / 2, math.pi / 2):
        ax_phase.axhline(y, color="0.4", linestyle=":", linewidth=0.8)
    lo = math.floor(min(phases.min(), -math.pi / 2) / (math.pi / 2))
    hi = math.ceil(max(phases.max(), math.pi / 2) / (math.pi / 2))
    ticks = [i * math.pi / 2 for i in range(lo, hi + 1)]
    ax_phase.set_yticks(ticks, [_pi_label(i) for i in range(lo, hi + 1)])
    ax_mag.set_ylabel("|X2'/X1'|")
    ax_phase.set_ylabel("phase (rad)")
    ax_phase.set_xlabel("input frequency (rad/s)")
    ax_mag.legend(loc="best", fontsize="small")


def _pi_label(i: int) -> str:
    """Label of i * pi / 2."""
    if i == 0:
        return "0"
    num, den = (i, 2) if i % 2 else (i // 2, 1)
    sign = "-" if num < 0 else ""
    num = abs(num)
    body = "\u03c0" if num == 1 else f"{num}\u03c0"
    return f"{sign}{body}" if den == 1 else f"{sign}{body}/2"
