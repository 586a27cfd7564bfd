"""The paper's Figs. 2 and 10 with the converged coefficients (variant ``exact``, issue 11).

MuJoCo runs the model built with ``variant="exact"`` (the plugin's tabulated two-sphere
coefficients); the independent reference runs the same Lagrangian through its coefficient
interface (:mod:`comparisons.reference.coefficients`, numeric Euler-Lagrange path) with the
coefficients of :mod:`hydro_plugin.exact`. The metrics are those of the paper variant's fig2 and
fig10 (comparisons/scenarios/trajectories.py), with the same tolerances. The reference is also
run with the paper's series to the paper's horizon, so the figures show what the truncation
changes and the notes give the contact-time shift.

Both sides use the same exact coefficient values, so the comparison checks the plugin's
dynamics (its forces dA/dd, the Jacobians, the coupled solve, the integration) with exact
coefficients; the coefficients themselves are checked against the zeta(3) closed forms at contact
and against converged direct solves (tests/test_exact.py, the ``exact_coefficients`` scenario).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons import reference
from comparisons.inputs import Input
from comparisons.mujoco_rollout import rollout
from comparisons.paper_inputs import fig2_inputs, fig10_inputs
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from comparisons.scenarios.trajectory_runs import (
    Trajectories,
    first_samples,
    plot_models,
    position_metric,
    reference_to_contact,
    trajectory_data,
)
from mjcf import builder

#: The paper's horizon of Figs. 2 and 10 (s): the reference runs to it (or to contact) whatever
#: the scenario's horizon, so the contact times are always those of the full figure.
PAPER_HORIZON = 100.0
#: Largest |MuJoCo - reference| contact time accepted (s): 20 steps of the default timestep.
CONTACT_TOLERANCE = 0.01
def simulate_exact(
    paper_config: builder.SystemConfig,
    inputs: Mapping[str, Input],
    t_end: float,
    progress: Progress = None,
) -> tuple[Trajectories, reference.ReferenceSolution, reference.ReferenceSolution]:
    """MuJoCo and the reference with ``exact`` coefficients for `paper_config`'s system.

    Returns the trajectories on the MuJoCo run's samples (horizon `t_end`), and the reference
    runs with exact and with the paper's coefficients to :data:`PAPER_HORIZON` or contact.
    """
    config = replace(paper_config, variant="exact")
    model = builder.build_model(config)
    every = max(1, int(round(0.05 / config.timestep)))
    run = rollout(model, inputs, t_end, sample_every=every, progress=progress)
    horizon = max(PAPER_HORIZON, float(run.t[-1]))
    exact_full = reference_to_contact(config, inputs, run.t, horizon)
    paper_full = reference_to_contact(replace(config, variant="paper"), inputs, run.t, horizon)
    tr = Trajectories(config, inputs, run, first_samples(exact_full, run.t.size), None)
    return tr, exact_full, paper_full


def _contact_time_metric(tr: Trajectories, exact_full: reference.ReferenceSolution) -> Metric:
    """|MuJoCo - reference| contact time; NaN (fails) when only one of them touched."""
    t_mj, t_ref = tr.mujoco.contact_time, exact_full.contact_time
    value = np.nan if t_mj is None or t_ref is None else abs(t_mj - t_ref)
    return Metric(float(value), CONTACT_TOLERANCE, "MuJoCo vs reference: contact time |dt| (s)")


def _fmt(t: float | None) -> str:
    return "no contact" if t is None else f"t = {t:.3f}"


def _shift_notes(
    tr: Trajectories,
    exact_full: reference.ReferenceSolution,
    paper_full: reference.ReferenceSolution,
) -> list[str]:
    t_e, t_p = exact_full.contact_time, paper_full.contact_time
    notes = [
        f"contact (spheres touch, the runs stop): reference with exact coefficients "
        f"{_fmt(t_e)}, with the paper's series {_fmt(t_p)}, MuJoCo (exact) "
        f"{_fmt(tr.mujoco.contact_time)}"
        + ("" if tr.mujoco.contact_time is not None else " (not reached within the horizon)")
    ]
    if t_e is not None and t_p is not None:
        notes.append(
            f"contact-time shift from the paper's truncated series to the converged "
            f"coefficients: {t_e - t_p:+.3f} s ({100 * (t_e - t_p) / t_p:+.2f} %)"
        )
    n = min(exact_full.t.size, paper_full.t.size)
    d_e = np.linalg.norm(exact_full.p[:n, 1] - exact_full.p[:n, 0], axis=-1)
    d_p = np.linalg.norm(paper_full.p[:n, 1] - paper_full.p[:n, 0], axis=-1)
    k = int(np.argmax(np.abs(d_e - d_p)))
    notes.append(
        f"largest separation difference exact - paper (reference, both before contact): "
        f"{d_e[k] - d_p[k]:+.4f} at t = {exact_full.t[k]:.2f} (d = {d_p[k]:.3f} with the series)"
    )
    return notes


def _data(tr: Trajectories, exact_full, paper_full) -> dict[str, object]:
    data = trajectory_data(tr)
    data["contact_time"] = {
        "mujoco": tr.mujoco.contact_time,
        "reference_exact": exact_full.contact_time,
        "reference_paper": paper_full.contact_time,
    }
    return data


def _plot(tr: Trajectories, paper_full: reference.ReferenceSolution, planar: bool, axes) -> None:
    """Top: the fig2/fig10 curves (MuJoCo solid, reference dashed) and the paper's series dotted.
    Bottom: the separation of the three runs, where the contact-time shift shows."""
    ax, ax_d = axes
    plot_models(ax, tr, planar)
    for i in range(2):
        p = paper_full.p[:, i]
        xy = (p[:, 0], p[:, 1]) if planar else (paper_full.t, p[:, 0])
        label = "reference, paper's series" if i == 0 else None
        ax.plot(*xy, ":", color="tab:grey", lw=1.0, label=label)
    ax.legend(loc="best", fontsize=7)

    def separation(p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p[:, 1] - p[:, 0], axis=-1)

    dim = tr.reference.p.shape[2]
    ax_d.plot(tr.mujoco.t, separation(tr.mujoco.centres[:, :, :dim]), color="tab:blue", lw=0.9,
              label="MuJoCo, exact")  # fmt: skip
    ax_d.plot(tr.reference.t, separation(tr.reference.p), "--", color="k", lw=0.6,
              label="reference, exact")  # fmt: skip
    ax_d.plot(paper_full.t, separation(paper_full.p), ":", color="tab:grey", lw=1.0,
              label="reference, paper's series")  # fmt: skip
    contact = sum(s.R for s in tr.config.spheres)
    ax_d.axhline(contact, color="tab:red", lw=0.6, ls="-.", label="contact")
    ax_d.set_xlabel("t")
    ax_d.set_ylabel("separation d")
    ax_d.legend(loc="best", fontsize=7)


def _exact_figure(
    name: str, title: str, config, inputs, until: float, tolerance: float, planar: bool,
    axes_layout: dict, note: str, out: Path, progress: Progress, horizon: float,
) -> ScenarioResult:  # fmt: skip
    """A paper figure rerun with exact coefficients: MuJoCo vs the reference, position error
    until `until` within `tolerance`, and the contact-time shift."""
    import matplotlib.pyplot as plt

    tr, exact_full, paper_full = simulate_exact(
        config, inputs, PAPER_HORIZON * horizon, progress
    )
    fig, axes = plt.subplots(2, 1, **axes_layout)
    _plot(tr, paper_full, planar, axes)
    axes[0].set_title(f"{title.split(' - ')[0]} (paper's series dotted)")
    metrics = {"mujoco_vs_reference": position_metric(tr, until, tolerance)}
    if tr.mujoco.contact_time is not None:
        metrics["contact_time"] = _contact_time_metric(tr, exact_full)
    return ScenarioResult(
        name=name,
        title=title,
        metrics=metrics,
        figure=save_figure(fig, out / f"{name}.png"),
        data=_data(tr, exact_full, paper_full),
        notes=_shift_notes(tr, exact_full, paper_full) + [note],
    )


def fig2_exact(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 2 with exact coefficients: MuJoCo vs the reference, and the contact-time shift."""
    return _exact_figure(
        "fig2_exact", "Fig. 2 with exact coefficients - attraction, contact-time shift",
        builder.line(), fig2_inputs(), 60.0, 2e-4, False, {"figsize": (7, 7)},
        "Along the line of centres the converged coupling is stronger than Eq. 3's N_x "
        "(20 % at contact: the paper's value is 17 % low) and the self excesses grow faster "
        "near contact, so the spheres attract faster as they close in.",
        out, progress, horizon,
    )  # fmt: skip


def fig10_exact(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 10 with exact coefficients: MuJoCo vs the reference, and the contact-time shift."""
    return _exact_figure(
        "fig10_exact", "Fig. 10 with exact coefficients - the spiral, contact-time shift",
        builder.planar(), fig10_inputs(), 40.0, 1e-3, True,
        {"figsize": (5.5, 8.5), "height_ratios": (2, 1)},
        "In the plane two errors of the series act in opposite senses: across the line of "
        "centres the paper's Eq. 9 self excess exceeds the converged one (four times far apart, "
        "Lamb's 3/4 in place of 3; about twice at 2.5 R and 1.15 times at contact, the "
        "coefficient table), while along it and in both couplings the series is too small.",
        out, progress, horizon,
    )  # fmt: skip
