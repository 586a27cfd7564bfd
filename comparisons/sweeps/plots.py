"""Heatmaps of a sweep: the drift rate over two swept parameters, the analytic band on top.

One figure per combination of the other swept parameters (``heatmap.png`` when there are none,
else ``heatmap_<name>=<value>_....png``), at most :data:`MAX_HEATMAPS`; with a single swept
parameter, a line plot (``heatmap.png``). The analytic attraction band's edges are drawn as curves
against the other axis when omega is an axis, as an outline otherwise. Grid points without a row
yet (an interrupted sweep) and points flagged ``invalid`` or ``failed`` (no drift rate) are left
blank; points with a non-finite parameter cannot be placed and are left out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from comparisons.sweeps.grid import (
    LINE_HOLD_PARAMETERS,
    Numerics,
    line_hold_config,
    parameters,
    swept,
)
from comparisons.sweeps.measure import band

#: Heatmaps drawn at most per sweep (one per combination of the parameters not on the axes).
MAX_HEATMAPS = 12
#: Fixed margins in inches (left, right, bottom, top) that fit the axis labels, ticks of up to
#: 7 characters, the colorbar's labels and a two-line title: matplotlib's tight_layout, which
#: measured them, cost ~60 ms a figure, a third of drawing it.
_MARGINS = (1.12, 0.38, 0.58, 0.52)


def heatmaps(
    rows: Sequence[Mapping[str, object]],
    out: Path | str,
    *,
    scenario: str = "line_hold",
    grid: Mapping[str, Sequence[float]] | None = None,
    axes: tuple[str, str] | None = None,
) -> list[Path]:
    """Drift-rate heatmaps of `rows` over `axes` with the analytic attraction band on top.

    One figure per combination of the other swept parameters (``heatmap.png`` when there are
    none), at most :data:`MAX_HEATMAPS`; with a single swept parameter, a line plot
    (``heatmap.png``); with none, nothing. Returns the paths written.
    """
    from matplotlib.colors import TwoSlopeNorm

    out = Path(out)
    rows = [r for r in rows if all(math.isfinite(float(r[n])) for n in parameters(scenario))]
    if not rows:
        return []
    names = swept(scenario, grid)
    if axes is None:
        if len(names) < 2:
            return _line_plot(rows, out, names, scenario) if names else []
        axes = (names[0], names[1])
    xname, yname = axes
    others = [n for n in names if n not in axes]
    groups: dict[tuple, list[Mapping[str, object]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[n] for n in others), []).append(row)
    paths = []
    for index, (values, group) in enumerate(sorted(groups.items())):
        if index >= MAX_HEATMAPS:
            break
        xs = np.array(sorted({float(r[xname]) for r in group}))
        ys = np.array(sorted({float(r[yname]) for r in group}))
        z = np.full((ys.size, xs.size), np.nan)
        for r in group:
            z[np.searchsorted(ys, r[yname]), np.searchsorted(xs, r[xname])] = r["drift_rate"]
        fig, ax = _figure((7.5, 5.5))
        finite = z[np.isfinite(z)]
        vmax = float(np.abs(finite).max()) if finite.size and np.abs(finite).max() > 0 else 1.0
        mesh = ax.pcolormesh(
            _edges(xs),
            _edges(ys),
            z,
            cmap="RdBu",
            norm=TwoSlopeNorm(vcenter=0.0, vmin=-vmax, vmax=vmax),
            shading="flat",
        )
        fig.colorbar(mesh, ax=ax, label="drift rate of the separation (< 0: attraction)")
        fixed = {n: v for n, v in zip(others, values, strict=True)}
        _draw_band(ax, group[0], fixed, xname, yname, xs, ys, scenario)
        ax.set_xlabel(_LABELS.get(xname, xname))
        ax.set_ylabel(_LABELS.get(yname, yname))
        base = {n: group[0][n] for n in parameters(scenario) if n not in axes}
        ax.set_title(
            f"{scenario}: drift rate, T = {group[0]['T']:g} s\n"
            + ", ".join(f"{n} = {v:g}" for n, v in base.items()),
            fontsize=9,
        )
        ax.set_xlim(_edges(xs)[0], _edges(xs)[-1])
        ax.set_ylim(_edges(ys)[0], _edges(ys)[-1])
        name = (
            "heatmap.png"
            if not others
            else "heatmap_" + "_".join(f"{n}={v:g}" for n, v in fixed.items()) + ".png"
        )
        fig.savefig(out / name, dpi=120)
        paths.append(out / name)
    return paths


_LABELS = {
    "omega": r"input frequency $\omega$ (rad/s)",
    "k": "spring stiffness k",
    "damping": "damping c",
    "mu1": r"$\mu_1$",
    "mu2": r"$\mu_2$",
    "d0": "initial separation d0",
    "amplitude": "input amplitude A",
}


def _figure(size: tuple[float, float]):  # noqa: ANN202 (matplotlib types)
    """A figure and its axes at the fixed margins, on the Agg canvas (no pyplot: nothing to
    close, no display backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    left, right, bottom, top = _MARGINS
    (w, h) = size
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h)
    return fig, fig.add_subplot()


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]))


def _band_at(base: Mapping[str, object], changes: Mapping[str, float]) -> tuple[float, float]:
    point = {n: float(base[n]) for n in LINE_HOLD_PARAMETERS}
    point.update(changes)
    try:
        config = line_hold_config(point, Numerics())
        return band(config, point["damping"])
    except (ValueError, ArithmeticError):  # no model there (negative k, mu = 0, overlap...)
        return math.nan, math.nan


def _draw_band(ax, base, fixed, xname, yname, xs, ys, scenario) -> None:  # noqa: ANN001
    """The analytic attraction band's edges: curves when omega is an axis, else its outline
    (line_hold only: the band is the paper's two-sphere linear response)."""
    if scenario != "line_hold":
        return
    base = {**base, **fixed}
    # the band of the linear response; rollouts add the distance-dependent mean force (README)
    label = "analytic attraction band (transfer.attraction_band)"
    if "omega" in (xname, yname):
        other, values = (yname, ys) if xname == "omega" else (xname, xs)
        if other == "amplitude":  # the linear band does not depend on the amplitude
            fine = np.linspace(values[0], values[-1], 2)
        else:
            fine = np.linspace(values.min(), values.max(), 200)
        edges = np.array([_band_at(base, {other: float(v)}) for v in fine])
        for i, (style, edge) in enumerate((("-", "lower"), ("--", "upper"))):
            w = edges[:, i]
            x, y = (w, fine) if xname == "omega" else (fine, w)
            ax.plot(x, y, style, color="k", lw=1.2, label=f"{label}, {edge} edge")
        ax.legend(fontsize=7, loc="upper left")
        return
    fx, fy = np.linspace(xs.min(), xs.max(), 80), np.linspace(ys.min(), ys.max(), 80)
    omega = float(base["omega"])
    inside = np.empty((fy.size, fx.size))
    for i, y in enumerate(fy):
        for j, x in enumerate(fx):
            lo, hi = _band_at(base, {xname: float(x), yname: float(y)})
            inside[i, j] = -1.0 if math.isnan(lo) else min(omega - lo, hi - omega)
    if inside.max() > 0 > inside.min():
        ax.contour(fx, fy, inside, levels=[0.0], colors="k", linewidths=1.2)
        ax.plot([], [], "k-", label=label + f" at omega = {omega:g}")
        ax.legend(fontsize=7, loc="upper left")


def _line_plot(rows, out: Path, names: list[str], scenario: str) -> list[Path]:  # noqa: ANN001
    name = names[0]
    rows = sorted(rows, key=lambda r: r[name])
    fig, ax = _figure((7.0, 4.0))
    ax.plot([r[name] for r in rows], [r["drift_rate"] for r in rows], "o-", ms=3)
    ax.axhline(0.0, color="grey", lw=0.6)
    if name == "omega":
        ok = [r for r in rows if not math.isnan(r["band_lo"])]
        lo, hi = (ok[0]["band_lo"], ok[0]["band_hi"]) if ok else (math.nan, math.nan)
        if not math.isnan(lo):
            ax.axvspan(lo, hi, color="tab:blue", alpha=0.15, label="analytic attraction band")
            ax.legend(fontsize=7)
    ax.set_xlabel(_LABELS.get(name, name))
    ax.set_ylabel("drift rate (< 0: attraction)")
    ax.set_title(f"{scenario}: drift rate, T = {rows[0]['T']:g} s", fontsize=9)
    path = out / "heatmap.png"
    fig.savefig(path, dpi=120)
    return [path]
