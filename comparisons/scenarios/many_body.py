"""Three spheres: the many-body effect that pairwise superposition misses (issue 11, item 3).

Three equal spheres (R = 1) on a line at spacing s. The converged 9 x 9 added-mass matrix of
:func:`hydro_plugin.exact.added_mass` (the many-body multipole solution) is set against the
pairwise superposition of the exact two-sphere coefficients (what any per-pair model computes,
even with converged pairs) and against the paper's series (Eqs. 3, 9, superposed).

The method of reflections gives the leading many-body term of the outer coupling independently.
Sphere 1 moving with U along the line induces the flow ``U R^3 / s^3`` at the middle sphere,
which (at rest) answers with a dipole whose on-axis flow at sphere 3 is ``-R^3 / s^3`` times
that; sphere 1's own flow there is ``U R^3 / (8 s^3)``. So the outer coupling along the line is
the pairwise one times ``1 - 8 R^3 / s^3 + O(s^-5)``; across it (equatorial fields, half and of
the other sign) ``1 + 4 R^3 / s^3 + O(s^-5)``. The three-body term is ``O(s^-6)`` in absolute
terms, the order of the self terms the paper keeps. The metrics check the solver against these
leading terms far apart (s = 20 R).

The plugin's ``exact`` variant runs three or more spheres with the many-body solve
(kernel.manybody with each pair's near field, kernel.near_field; degree L chosen at qpos0); the
scenario builds such a model and reports the degree, and tests/test_exact_manybody_plugin.py
measures this screening in MuJoCo's dynamics.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from comparisons.reference import coefficients as co
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from hydro_plugin import exact
from mjcf import builder
from mjcf.config import InternalMassConfig, SphereConfig, SystemConfig

#: The issue's spacing (radii) for the table.
SPACING = 2.5
#: Spacings (radii) of the figure; below about 2.2 the many-body solve needs L > 30 (seconds).
SPACINGS = (2.2, 2.35, 2.5, 2.75, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0, 10.0, 14.0, 20.0)
#: Spacing of the check against the reflections' leading terms, and their coefficients.
FAR_SPACING = 20.0
REFLECTION = {"along": -8.0, "across": 4.0}
#: Relative tolerance of the many-body solve (of the largest entry of A).
TOL = 1e-8
UNIT = 4.0 / 3.0 * math.pi  # rho x sphere volume, rho = R = 1


def three_on_a_line(s: float) -> dict[str, dict[str, float]]:
    """Entries of A (beyond the isolated 1/2, units rho V) for spacing s: many-body, pairwise
    exact, pairwise paper. Keys: outer/neighbour coupling and end/middle self, along/across."""
    centres = np.array([[0.0, 0.0, 0.0], [s, 0.0, 0.0], [2.0 * s, 0.0, 0.0]])
    A = exact.added_mass(centres, np.ones(3), tol=TOL).A / UNIT
    many = {
        "outer coupling along": A[0, 6],
        "outer coupling across": A[1, 7],
        "neighbour coupling along": A[0, 3],
        "neighbour coupling across": A[1, 4],
        "end self along": A[0, 0] - 0.5,
        "end self across": A[1, 1] - 0.5,
        "middle self along": A[3, 3] - 0.5,
        "middle self across": A[4, 4] - 0.5,
    }
    out = {"many-body": many}
    for name, c in (("pairwise exact", co.EXACT), ("pairwise paper", co.PAPER)):
        near = c.at(1.0, 1.0, 1.0, s).value / UNIT  # (alpha_1, alpha_2, C_x, beta_1, beta_2, C_y)
        far = c.at(1.0, 1.0, 1.0, 2.0 * s).value / UNIT
        out[name] = {
            "outer coupling along": far[2],
            "outer coupling across": far[5],
            "neighbour coupling along": near[2],
            "neighbour coupling across": near[5],
            "end self along": near[0] + far[0],
            "end self across": near[3] + far[3],
            "middle self along": 2.0 * near[0],
            "middle self across": 2.0 * near[3],
        }
    return out


def screening(s: float) -> tuple[float, float]:
    """Many-body over pairwise exact outer coupling, minus 1, (along, across) at spacing s."""
    t = three_on_a_line(s)
    return tuple(
        t["many-body"][f"outer coupling {k}"] / t["pairwise exact"][f"outer coupling {k}"] - 1.0
        for k in ("along", "across")
    )


def plugin_refusal() -> str:
    """What MuJoCo's fluid plugin does with three spheres and variant 'exact': the degree of its
    many-body solve, or its refusal."""
    spheres = tuple(
        SphereConfig(R=1.0, m=1.0, position=(SPACING * i, 0.0), mass=InternalMassConfig(1.0))
        for i in range(3)
    )
    config = SystemConfig(name="three", rho=1.0, spheres=spheres, variant="exact")
    try:
        with warnings.catch_warnings():  # the plugin also warns; its error is the finding
            warnings.simplefilter("ignore", RuntimeWarning)
            model = builder.build_model(config)
    except Exception as exc:  # the plugin's refusal, whatever its type, is the finding
        return f"{type(exc).__name__}: {exc}"
    from hydro_plugin import check

    return (
        f"the model compiles and runs with the many-body solve at degree L = "
        f"{check(model).degree} (the config's tolerance, chosen at qpos0)"
    )


def three_spheres_scenario(
    out: Path, progress: Progress = None, horizon: float = 1.0
) -> ScenarioResult:
    """Three spheres on a line: many-body coupling against pairwise superposition."""
    import matplotlib.pyplot as plt

    table = three_on_a_line(SPACING)
    ratios = []
    for k, s in enumerate(SPACINGS):
        ratios.append(screening(s))
        if progress is not None:
            progress((k + 1) / len(SPACINGS))
    ratios = np.array(ratios)
    far = dict(zip(("along", "across"), ratios[SPACINGS.index(FAR_SPACING)], strict=True))
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    s = np.array(SPACINGS)
    for j, (key, colour) in enumerate((("along", "C0"), ("across", "C3"))):
        ax.loglog(s, np.abs(ratios[:, j]), "o-", color=colour, label=f"exact, {key} the line")
        ax.loglog(s, abs(REFLECTION[key]) / s**3, "--", color=colour, lw=0.8,
                  label=f"reflections, {REFLECTION[key]:+g} R^3/s^3")  # fmt: skip
    ax.set_xlabel("spacing s / R")
    ax.set_ylabel("|many-body / pairwise - 1|, outer coupling")
    ax.set_title("Three spheres on a line: the middle sphere screens the outer pair")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    figure = save_figure(fig, out / "three_spheres.png")
    rows = ["| entry (rho V) | many-body | pairwise exact | pairwise paper | many/pairwise - 1 |",
            "|---|---:|---:|---:|---:|"]  # fmt: skip
    for key, value in table["many-body"].items():
        pe, pp = table["pairwise exact"][key], table["pairwise paper"][key]
        rows.append(
            f"| {key} | {value:.6f} | {pe:.6f} | {pp:.6f} | {100 * (value / pe - 1):+.1f} % |"
        )
    at = dict(zip(("along", "across"), ratios[SPACINGS.index(SPACING)], strict=True))
    notes = [
        f"Three equal spheres on a line at spacing {SPACING:g} R (A to {TOL:g} of its largest "
        "entry, hydro_plugin.exact.added_mass):\n\n" + "\n".join(f"  {r}" for r in rows),
        f"The outer coupling along the line is {100 * -at['along']:.1f} % smaller in magnitude "
        f"than the pairwise one, across it {100 * at['across']:.1f} % larger; the leading "
        "reflection terms -8 R^3/s^3 and +4 R^3/s^3 give "
        f"{-800 / SPACING**3:.0f} % and {400 / SPACING**3:+.0f} % here (higher reflections are "
        "not small at this spacing).",
        "MuJoCo's plugin with variant 'exact' and three spheres: "
        f"{plugin_refusal()}; tests/test_exact_manybody_plugin.py measures the screening in its "
        "dynamics.",
    ]
    metrics = {
        f"reflection_{key}": Metric(
            abs(far[key] * FAR_SPACING**3 - REFLECTION[key]) / abs(REFLECTION[key]),
            0.05,
            f"outer coupling {key} the line at s = {FAR_SPACING:g} R: (many-body/pairwise - 1) "
            f"s^3 vs the reflections' {REFLECTION[key]:+g}, relative",
        )
        for key in ("along", "across")
    }
    return ScenarioResult(
        name="three_spheres",
        title="Three spheres - many-body screening against pairwise superposition",
        metrics=metrics,
        figure=figure,
        data={
            "spacing": SPACING,
            "table": table,
            "spacings": list(SPACINGS),
            "outer_coupling_ratio_minus_1": {
                "along": ratios[:, 0].tolist(),
                "across": ratios[:, 1].tolist(),
            },  # fmt: skip
        },
        notes=notes,
    )
