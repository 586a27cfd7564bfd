"""What the paper's truncation costs: paper and lamb against exact coefficients (issue 11, item 3).

The table and the plot are :mod:`comparisons.coefficient_table`'s (which
``scripts/exact_coefficients.py`` prints too): equal spheres and radii 1 : 0.5, Cs and Cc along
and across the line of centres in units of rho x (sphere volume). The metrics check the
converged coefficients where something independent is known:

- at contact, two equal spheres: ``Cs + Cc = (9/8) zeta(3) - 1`` and ``Cs - Cc = (3/2) zeta(3)
  - 1`` along the line of centres (closed forms);
- the tabulated interpolant the plugin uses against direct solves, on the script's rows;
- far apart, the axial self excess against Lamb's next term: exact / paper = 1 + 3 R^2/d^2 +
  O(d^-4) for equal spheres (the issue's ``9 a^6 b^5 / (2 c^8)``).

The notes add the change of the attraction band of Figs. 4 and 7: the band edges are the zero
``sqrt(k / mu2)`` and the pole ``sqrt(k (M2 + mu2) / (M2 mu2))`` of the closed-form transfer
function (comparisons.transfer.closed_form.zero_pole), and only the passive sphere's effective
mass M2 (its self excess along the line for Fig. 4, across for Fig. 7) depends on the
coefficients; the coupling scales H but does not move the band.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from scipy.special import zeta

from comparisons import coefficient_table
from comparisons.reference import coefficients as co
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, replace_atomically
from comparisons.transfer.roles import roles
from hydro_plugin import exact
from mjcf import builder

#: Separation (in radii) of the far-field check against Lamb's next term.
FAR_D_OVER_R = 16.0
#: Separations d (R = 2, the paper's spheres) at which the attraction band is evaluated.
BAND_D = (8.0, 5.0, 4.4, 4.1)


def contact_closed_form_error() -> tuple[float, float, float]:
    """(largest |exact - closed form| of Cs +- Cc at contact, Cs, Cc), equal spheres, rho V."""
    c = exact.contact_excess(1.0, 1.0)
    unit = 4.0 / 3.0 * math.pi
    Cs, Cc = 0.5 + c.alpha_1 / unit, c.C_x / unit
    z3 = float(zeta(3))
    return max(abs(Cs + Cc - (9 / 8 * z3 - 1)), abs(Cs - Cc - (1.5 * z3 - 1))), Cs, Cc


def far_field_next_term(d_over_R: float = FAR_D_OVER_R) -> float:
    """(exact / paper - 1) of the axial self excess over Lamb's next term 3 R^2 / d^2, minus 1
    (equal spheres, R = 1): O(d^-2)."""
    e = co.EXACT.at(1.0, 1.0, 1.0, d_over_R).value[0]
    p = co.PAPER.at(1.0, 1.0, 1.0, d_over_R).value[0]
    return (e / p - 1.0) / (3.0 / d_over_R**2) - 1.0


def band_edges(
    config: builder.SystemConfig, coefficients: co.Coefficients, d: float
) -> tuple[float, float]:
    """Undamped attraction band (zero, pole) of `config` (one commanded, one compliant mass) at
    separation d with `coefficients` (module docstring)."""
    r = roles(config)
    s1, s2 = config.spheres
    b = config.spheres[r.passive]
    value = coefficients.at(config.rho, s1.R, s2.R, d).value
    self_excess = value[r.passive] if r.along_line else value[3 + r.passive]
    M2 = b.m + 2.0 / 3.0 * math.pi * config.rho * b.R**3 + self_excess
    mu2, k = b.mass.mu, b.mass.k
    return math.sqrt(k / mu2), math.sqrt(k * (M2 + mu2) / (M2 * mu2))


def band_table() -> list[str]:
    """Markdown rows: the pole edge of Figs. 4 and 7 over separation, per coefficient set."""
    fig4, fig7 = builder.line_compliant(k=45.0), builder.perpendicular()
    z4, z7 = band_edges(fig4, co.PAPER, 8.0)[0], band_edges(fig7, co.PAPER, 8.0)[0]
    rows = [
        "| d (R = 2) | Fig. 4 pole, paper = lamb | exact | Fig. 7 pole, paper | lamb | exact |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for d in BAND_D:
        p4 = [band_edges(fig4, c, d)[1] for c in (co.PAPER, co.EXACT)]
        p7 = [band_edges(fig7, c, d)[1] for c in (co.PAPER, co.LAMB, co.EXACT)]
        rows.append(
            f"| {d:g} | {p4[0]:.5f} | {p4[1]:.5f} | {p7[0]:.5f} | {p7[1]:.5f} | {p7[2]:.5f} |"
        )
    rows += ["", f"(the other edge, the zero sqrt(k/mu2), is {z4:.4f} and {z7:.4f} rad/s)"]
    return rows


def _plot(s, tmp: Path) -> None:
    """The table module's plot into `tmp` (drawn as a .png beside it, then moved onto it)."""
    png = tmp.with_name(tmp.name + ".png")
    try:
        s.plot(png)
        os.replace(png, tmp)
    finally:
        png.unlink(missing_ok=True)


def _table_note(intro: str, rows: list[str]) -> str:
    """A report note holding a markdown table (indented into its list item)."""
    return intro + "\n\n" + "\n".join(f"  {r}" for r in rows)


def exact_coefficients_scenario(
    out: Path, progress: Progress = None, horizon: float = 1.0
) -> ScenarioResult:
    """Paper and lamb against exact two-sphere coefficients: table, plot, attraction band."""
    s = coefficient_table
    tables, worst = [], 0.0
    for R1, R2 in ((1.0, 1.0), (1.0, 0.5)):
        rows, w = s.coefficient_rows(R1, R2)
        worst = max(worst, w)
        tables.append(s.header(R1 != R2) + rows)
        if progress is not None:
            progress(0.4 * len(tables))
    figure = replace_atomically(out / "exact_coefficients.png", lambda tmp: _plot(s, tmp))
    closed, Cs, Cc = contact_closed_form_error()
    far = far_field_next_term()
    units = (
        "units rho x (volume of sphere 1); Cs includes the isolated 1/2; paper: Eqs. 3, 9; "
        "lamb: 1/4 of the self excess across; exact: hydro_plugin.exact, direct solves "
        "(`python scripts/exact_coefficients.py --out DIR` writes these tables and more)"
    )
    notes = [
        _table_note(f"Two equal spheres (R = 1), {units}:", tables[0]),
        _table_note("Radii 1 and 0.5 (Cs2: the small sphere's self term along):", tables[1]),
        f"At contact (equal spheres) the converged Cs = {Cs:.5f}, Cc = {Cc:.5f} along the line: "
        f"the paper's coupling -0.1875 is {100 * (1 - 0.1875 / -Cc):.0f} % low and its self "
        f"excess 0.02344 a third of the true {Cs - 0.5:.5f}. Across the line the paper's self "
        "excess is Lamb's times 4: its relative error tends to 3 far apart.",
        _table_note(
            "Attraction band of Figs. 4 and 7 (rad/s; input frequencies at which the passive "
            "sphere's response attracts, the closed-form H's zero to its pole): the pole with "
            "each coefficient set as the spheres close in",
            band_table(),
        ),
    ]
    return ScenarioResult(
        name="exact_coefficients",
        title="Exact coefficients against the paper's and Lamb's truncated series",
        metrics={
            "contact_closed_forms": Metric(
                closed, 1e-6, "exact at contact vs zeta(3) closed forms (Cs +- Cc, equal spheres)"
            ),
            "interpolant": Metric(
                worst, 1e-6, "tabulated interpolant vs direct solves: max relative deviation"
            ),
            "far_field_next_term": Metric(
                abs(far),
                0.05,
                f"exact/paper - 1 of the axial self excess at d = {FAR_D_OVER_R:g} R vs Lamb's "
                "next term 3 R^2/d^2: relative deviation",
            ),
        },
        figure=figure,
        data={
            "contact": {"Cs": Cs, "Cc": Cc, "closed_form_error": closed},
            "interpolant_worst": worst,
            "far_field_next_term": far,
            "band_pole": {
                name: {
                    str(d): {c.name: band_edges(cfg, c, d)[1] for c in co.BY_VARIANT.values()}
                    for d in BAND_D
                }
                for name, cfg in (
                    ("fig4", builder.line_compliant(k=45.0)),
                    ("fig7", builder.perpendicular()),
                )
            },
        },
        notes=notes,
    )
