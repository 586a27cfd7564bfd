"""The trajectory scenarios (Figs. 2, 5, 8, 10): MuJoCo rollout, reference and averaged model.

Trajectory samples are taken every 0.5 s from t = 0. Curves: MuJoCo solid, reference dashed,
averaged dotted. Every metric's label states the window it compares (the runs' horizons scale
with ``horizon``; a run stops at contact).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from comparisons import transfer
from comparisons.averaged import averaged
from comparisons.inputs import Input, Sinusoid, continuous_switch
from comparisons.paper_inputs import fig2_inputs, fig10_inputs
from comparisons.scenarios.result import (
    Metric,
    Progress,
    ScenarioResult,
    save_figure,
)
from comparisons.scenarios.trajectory_runs import (
    Trajectories,
    compared_samples,
    contact_notes,
    plot_models,
    position_metric,
    reference_separation,
    separation_error,
    simulate,
    trajectory_data,
    window_label,
)
from mjcf import builder


def fig2(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 2: both masses commanded, xi1 = cos t, xi2 = cos(t - 11 pi/12): attraction."""
    import matplotlib.pyplot as plt

    tr = simulate(builder.line(), fig2_inputs(), 100.0 * horizon, progress)
    avg_error, avg_until = separation_error(tr, d_min=6.0)
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_models(ax, tr, planar=False)
    ax.set_title("Fig. 2: attraction with both masses commanded")
    return ScenarioResult(
        name="fig2",
        title="Fig. 2 - attraction with both masses commanded",
        metrics={
            "mujoco_vs_reference": position_metric(tr, 60.0, 2e-4),
            "averaged_vs_reference": Metric(
                avg_error,
                0.25,
                "averaged vs reference: max separation error while d >= 6 "
                f"(t <= {window_label(avg_until)})",
                compared=compared_samples(tr, avg_until),
            ),
        },
        figure=save_figure(fig, out / "fig2.png"),
        data=trajectory_data(tr),
        notes=contact_notes(tr)
        + [
            "The averaged model (Eqs. 4, 6) starts its slow motion at the oscillation centres "
            "implied by the zero-momentum start and moves each sphere with inertia M_i + mu_i; "
            "its separation error against the full model grows steadily, not only near "
            "contact: " + _separation_errors(tr, (20.0, 40.0, avg_until)) + " (the paper's "
            "Fig. 2 shows it close until near collision; the start at x = -4, 4 with zero total "
            "momentum is this product's choice, the paper gives none)."
        ],
    )


def _separation_errors(tr: Trajectories, times) -> str:
    """'|d_avg - d_ref| = e at t = t (d = d), ...' at the given times (reference samples)."""
    d_ref = reference_separation(tr)
    n = min(len(d_ref), len(tr.averaged.separation))
    t = tr.reference.t[:n]
    cells = []
    for when in times:
        k = int(np.argmin(np.abs(t - when)))
        error = abs(tr.averaged.separation[k] - d_ref[k])
        cells.append(f"{error:.2f} at t = {t[k]:.0f} (d = {d_ref[k]:.1f})")
    return "|d_avg - d_ref| = " + ", ".join(cells)


#: Fig. 5's switch from 3.2 rad/s (attraction) to 2 rad/s (repulsion); the paper gives none.
FIG5_SWITCH = 20.0


def fig5_inputs() -> dict[str, Input]:
    """Fig. 5: xi1 at 3.2 rad/s, then 2 rad/s from FIG5_SWITCH (position and rate continuous)."""
    return {"xi1": continuous_switch(Sinusoid(1.0, 3.2), 2.0, FIG5_SWITCH)}


def fig5(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 5: one commanded mass (mu1 = 20, mu2 = 5, k = 45): attraction, then repulsion."""
    import matplotlib.pyplot as plt

    config = builder.line_compliant(mu=(20.0, 5.0), k=45.0)
    inputs = fig5_inputs()
    # never shorter than 60 s: the approach has to turn around after the switch to be seen
    tr = simulate(config, inputs, max(100.0 * horizon, 60.0), progress)
    t_end = float(tr.mujoco.t[-1])
    drive = inputs["xi1"]
    before, after = 2 * np.pi / drive.first.omega, 2 * np.pi / drive.second.omega  # periods

    def mean_d(t: float, period: float, d: np.ndarray | None = None) -> float:
        """Separation (MuJoCo's, or `d` on its samples) averaged over one drive period centred
        on t."""
        mask = np.abs(tr.mujoco.t - t) <= period / 2
        return float((tr.mujoco.separation if d is None else d)[mask].mean())

    xi2 = tr.mujoco.joint("xi2")
    reach = (1.0 - builder.MASS_RADIUS_FRACTION) * config.spheres[1].R
    at_limit = np.flatnonzero(np.abs(xi2) >= reach - 1e-3)
    t_limit = float(tr.mujoco.t[at_limit[0]]) if at_limit.size else None
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 6))
    plot_models(ax, tr, planar=False)
    ax.axvline(FIG5_SWITCH, color="grey", lw=0.6)
    ax.set_title("Fig. 5: attraction at 3.2 rad/s, repulsion at 2 rad/s")
    ref_xi2 = tr.reference.s[:, 1]
    ax2.plot(tr.mujoco.t, tr.mujoco.joint("xi1"), color="k", lw=0.8,
             label=r"$\xi_1$ MuJoCo (commanded)")  # fmt: skip
    ax2.plot(tr.mujoco.t, xi2, color="tab:green", lw=0.8, label=r"$\xi_2$ MuJoCo")
    ax2.plot(tr.reference.t, ref_xi2, "--", color="tab:olive", lw=0.7, label=r"$\xi_2$ reference")
    for sign in (-1, 1):
        ax2.axhline(sign * reach, color="tab:red", lw=0.6, ls="-.",
                    label=r"$\xi_2$ joint range" if sign > 0 else None)  # fmt: skip
    ax2.set_xlim(FIG5_SWITCH - 10, FIG5_SWITCH + 10)
    ax2.set_xlabel("t")
    ax2.set_ylabel(r"internal-mass position $\xi$")
    ax2.legend(fontsize=7, loc="upper right")
    d = tr.mujoco.separation
    d_switch = float(np.interp(FIG5_SWITCH, tr.mujoco.t, d))
    # the last full drive period before the switch, and the last one at the end, of each model
    grown = [mean_d(t_end - after / 2, after, s) - mean_d(FIG5_SWITCH - before / 2, before, s)
             for s in (d, tr.averaged.separation)]  # fmt: skip
    centres = np.arange(FIG5_SWITCH + after / 2, t_end - after / 2, 0.25)
    means = np.array([mean_d(t, after) for t in centres])
    lowest = int(np.argmin(means))
    gap = means[lowest] - sum(sp.R for sp in config.spheres)
    notes = contact_notes(tr) + [
        f"switch at t = {FIG5_SWITCH:g} s (the paper gives none) to amplitude "
        f"{drive.second.amplitude:.4f} at {drive.second.omega:g} rad/s (position and rate "
        f"continuous; the drive was 1 at {drive.first.omega:g} rad/s); MuJoCo separation "
        f"{d[0]:.2f} -> {d_switch:.2f} at the switch -> {d[-1]:.2f} at t = {t_end:.0f}. "
        f"Repulsion is not prompt: the period-mean separation goes on falling after the "
        f"switch, to {means[lowest]:.2f} at t = {centres[lowest]:.0f} ({gap:.2f} from "
        f"contact), and only then rises",
        "the averaged model's passive response comes from the transfer function (Sec. II.C); "
        "with a compliant mass its Eq. 4 force is of the order of the terms it drops: "
        f"period-mean separation from the switch to t = {t_end:.0f}, MuJoCo {grown[0]:+.2f}, "
        f"averaged {grown[1]:+.2f} (which starts to repel at once at the switch)",
        f"compliant mass: max |xi2| = {np.abs(xi2).max():.3f}, joint range +-{reach:.2f} "
        + (
            f"reached at t = {t_limit:.2f}; MuJoCo and the reference (which has no limit) part "
            "there"
            if t_limit is not None
            else "never reached"
        ),
    ]
    return ScenarioResult(
        name="fig5",
        title="Fig. 5 - one commanded mass: attraction, then repulsion",
        metrics={
            "mujoco_vs_reference": position_metric(
                tr, tr.mujoco.t[-1] if t_limit is None else t_limit, 2e-3
            ),
            "attraction_before_switch": Metric(
                mean_d(FIG5_SWITCH - before / 2, before) - mean_d(before / 2, before),
                0.0,
                "change of the separation's mean over one drive period, from the first period "
                "to the last before the switch (attraction: < 0)",
            ),
            "repulsion_after_switch": Metric(
                mean_d(t_end - 13.0, after) - mean_d(t_end - 3.0, after),
                0.0,
                "minus the change of its period mean over the last 10 s (repulsion: < 0)",
            ),
        },
        figure=save_figure(fig, out / "fig5.png"),
        data=trajectory_data(tr),
        notes=notes,
    )


def fig8_inputs() -> dict[str, Input]:
    """Fig. 8: eta1 = cos(1.5 t) (perpendicular to the line of centres)."""
    return {"eta1": Sinusoid(1.0, 1.5)}


def _plane_scenario(
    name: str,
    title: str,
    tr: Trajectories,
    error_until: float,
    out: Path,
    figsize: tuple[float, float],
    notes: list[str],
) -> ScenarioResult:
    """A planar trajectory scenario: drawn as y against x, judged on the position error."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    plot_models(ax, tr, planar=True)
    ax.set_title(title.replace(" - ", ": "))
    return ScenarioResult(
        name=name,
        title=title,
        metrics={"mujoco_vs_reference": position_metric(tr, error_until, 1e-3)},
        figure=save_figure(fig, out / f"{name}.png"),
        data=trajectory_data(tr),
        notes=contact_notes(tr) + notes,
    )


def fig8(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 8: perpendicular actuation at 1.5 rad/s from (-4, 0), (4, 0): attraction along x."""
    tr = simulate(builder.perpendicular(), fig8_inputs(), 200.0 * horizon, progress)
    half = 0.5 * float(tr.mujoco.t[-1])
    near = averaged(tr.config, tr.inputs, tr.mujoco.t, near_field=True)
    phases = [float(transfer.bode(transfer.analytic_transfer(tr.config, c), np.array([1.5]))[1][0])
              for c in (None, 0.3)]  # fmt: skip
    runs = ((tr.mujoco.t, tr.mujoco.separation), (tr.averaged.t, tr.averaged.separation),
            (near.t, near.separation))  # fmt: skip
    closed = [float(np.interp(half, t, s) - s[0]) if t[-1] >= half else math.nan
              for t, s in runs]  # fmt: skip
    note = (
        "With a compliant mass the paper's mean force (Eq. 10) is itself of order d^-7, the order "
        "of the terms it drops (the d-dependence of M_i, the coupled mechanical connection): by "
        f"t = {half:.0f} the separation changed by {closed[0]:+.2f} in MuJoCo and "
        f"{closed[1]:+.2f} in the averaged model ({closed[1] / closed[0]:.2f} of it); the "
        f"averaged model with those terms (comparisons/averaged/, near_field=True) gives "
        f"{closed[2]:+.2f}. The paper quotes a phase offset of about -0.5 rad at 1.5 rad/s; "
        f"with its parameters H(1.5 i) has phase {phases[0]:+.2f} rad undamped (the run here) "
        f"and {phases[1]:+.2f} rad with the Bode figure's damping c = 0.3: its -0.5 is not "
        "reproduced."
    )
    return _plane_scenario(
        "fig8",
        "Fig. 8 - perpendicular actuation, attraction along x",
        tr,
        np.inf,
        out,
        (7, 3.5),
        [note],
    )


def fig10(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 10: planar, xi1 = cos 4t, xi2 = -cos 4t from (-4, -4), (4, 4): the spiral."""
    tr = simulate(builder.planar(), fig10_inputs(), 100.0 * horizon, progress)
    note = (
        "The averaged model's transverse force is derived from the Eq. 12 Lagrangian: Eq. 14 as "
        "printed is its negative for these inputs (it would turn the line of centres "
        "counter-clockwise, against the full model) and is not equal and opposite on the two "
        "spheres (comparisons/averaged/, transverse='paper'). The start (-4, -4), (4, 4) is the "
        "paper's text (theta = pi/4); its caption says (-4, 4), (4, 4)."
    )
    return _plane_scenario(
        "fig10", "Fig. 10 - planar actuation, the spiral", tr, 40.0, out, (5.5, 5.5), [note]
    )
