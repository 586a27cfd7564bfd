"""Running a trajectory scenario's three models, and what the figures and metrics take from
them: the MuJoCo rollout, the full-Lagrangian reference to contact, and the averaged model,
sampled on the rollout's times (:class:`Trajectories`); their position and separation errors,
samples for metrics.json, contact notes and the common plot.

Trajectory samples are taken every 0.5 s from t = 0. Curves: MuJoCo solid, reference dashed,
averaged dotted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from comparisons import reference
from comparisons.averaged import averaged
from comparisons.inputs import Input
from comparisons.mujoco_rollout import Rollout, rollout
from comparisons.scenarios.result import Metric, Progress, config_parameters
from comparisons.systems import reference_positions, reference_system
from mjcf import builder

JSON_DT = 0.5  # seconds between the samples written to metrics.json
COLOURS = ("tab:blue", "tab:orange")


@dataclass
class Trajectories:
    """The three models of one scenario, sampled on the MuJoCo run's times."""

    config: builder.SystemConfig
    inputs: Mapping[str, Input]
    mujoco: Rollout
    reference: reference.ReferenceSolution
    averaged: object | None  # comparisons.averaged.AveragedSolution

    @property
    def planar(self) -> bool:
        return self.reference.p.shape[2] == 2


#: Sample spacing of the reference runs that look for contact beyond the MuJoCo run (s).
CONTACT_DT = 0.05


def reference_to_contact(
    config: builder.SystemConfig, inputs: Mapping[str, Input], t: np.ndarray, t_end: float
) -> reference.ReferenceSolution:
    """The reference of `config` sampled at `t` and on from there to `t_end` (or to contact)."""
    extra = np.arange(t[-1] + CONTACT_DT, t_end + 1e-9, CONTACT_DT)
    return reference.integrate(
        reference_system(config, inputs),
        np.concatenate([t, extra]),
        p0=reference_positions(config),
    )


def first_samples(sol: reference.ReferenceSolution, n: int) -> reference.ReferenceSolution:
    """The first n samples of `sol` (its contact time kept)."""
    return replace(sol, t=sol.t[:n], p=sol.p[:n], v=sol.v[:n], s=sol.s[:n], s_dot=sol.s_dot[:n])


def simulate(
    config: builder.SystemConfig,
    inputs: Mapping[str, Input],
    t_end: float,
    progress: Progress,
    with_averaged: bool = True,
) -> Trajectories:
    """MuJoCo, the reference on its samples and the averaged model. Where MuJoCo stopped at
    contact before `t_end`, the reference runs on to its own contact (or `t_end`), so its
    contact time is found even when it touches a little after MuJoCo."""
    model = builder.build_model(config)
    every = max(1, int(round(0.05 / config.timestep)))
    run = rollout(model, inputs, t_end, sample_every=every, progress=progress)
    sol = first_samples(reference_to_contact(config, inputs, run.t, t_end), run.t.size)
    avg = averaged(config, inputs, run.t) if with_averaged else None
    return Trajectories(config, inputs, run, sol, avg)


def compared_until(tr: Trajectories, t_max: float) -> float:
    """The end of the window :func:`max_position_error` compares: the last sample time up to
    `t_max` that both runs reached (a run stops at contact or at its horizon)."""
    n = min(len(tr.reference.t), len(tr.mujoco.t))
    t = tr.mujoco.t[:n]
    return float(t[t <= t_max + 1e-9][-1])


def max_position_error(tr: Trajectories, t_max: float) -> float:
    """max |p_MuJoCo - p_reference| over samples with t <= t_max (both runs still going)."""
    n = min(len(tr.reference.t), len(tr.mujoco.t))
    dim = tr.reference.p.shape[2]
    mask = tr.mujoco.t[:n] <= t_max + 1e-9
    return float(np.abs(tr.mujoco.centres[:n, :, :dim][mask] - tr.reference.p[:n][mask]).max())


def compared_samples(tr: Trajectories, until: float) -> int:
    """How many samples both runs have with 0 < t <= `until` (t = 0 is their common start)."""
    n = min(len(tr.reference.t), len(tr.mujoco.t))
    t = tr.mujoco.t[:n]
    return int(np.count_nonzero((t > t[0]) & (t <= until + 1e-9)))


def window_label(until: float) -> str:
    return f"{until:.0f}" if until >= 10 else f"{until:.3g}"


def position_metric(tr: Trajectories, t_max: float, tolerance: float) -> Metric:
    """MuJoCo vs reference max position error up to `t_max`, labelled with the window compared
    (fails as "nothing compared" with fewer than two samples after t = 0)."""
    until = compared_until(tr, t_max)
    return Metric(
        max_position_error(tr, until),
        tolerance,
        f"MuJoCo vs reference: max position error, t <= {window_label(until)}",
        compared=compared_samples(tr, until),
    )


def reference_separation(tr: Trajectories) -> np.ndarray:
    """The reference run's centre distance of spheres 1 and 2 at its samples."""
    return np.linalg.norm(tr.reference.p[:, 1] - tr.reference.p[:, 0], axis=-1)


def separation_error(tr: Trajectories, d_min: float) -> tuple[float, float]:
    """Averaged vs reference separation error while the reference separation stays >= d_min.

    Returns (max error, time the reference separation first fell below d_min).
    """
    d_ref = reference_separation(tr)
    d_avg = tr.averaged.separation
    n = min(len(d_ref), len(d_avg))
    below = np.flatnonzero(d_ref[:n] < d_min)
    end = below[0] if below.size else n
    if end == 0:
        return math.nan, float(tr.reference.t[0])
    return float(np.abs(d_avg[:end] - d_ref[:end]).max()), float(tr.reference.t[end - 1])


def _samples(t: np.ndarray, p: np.ndarray, planar: bool) -> dict[str, list[float]]:
    times = np.arange(0.0, t[-1] + 1e-9, JSON_DT)
    out: dict[str, list[float]] = {}
    for k, axis in enumerate(("x", "y") if planar else ("x",)):
        for i in range(2):
            out[f"{axis}{i + 1}"] = np.interp(times, t, p[:, i, k]).tolist()
    return out


def trajectory_data(tr: Trajectories) -> dict[str, object]:
    t_end = tr.mujoco.t[-1]
    data: dict[str, object] = {
        "t": np.arange(0.0, t_end + 1e-9, JSON_DT).tolist(),
        "mujoco": _samples(tr.mujoco.t, tr.mujoco.centres, tr.planar),
        "reference": _samples(tr.reference.t, tr.reference.p, tr.planar),
        "parameters": config_parameters(tr.config, tr.inputs),
        "initial_state": {
            "joints": list(tr.mujoco.joint_names),
            "qpos": tr.mujoco.qpos[0].tolist(),
            "qvel": tr.mujoco.qvel[0].tolist(),
        },
        "contact_time": {
            "mujoco": tr.mujoco.contact_time,
            "reference": tr.reference.contact_time,
        },
    }
    if tr.averaged is not None:
        data["averaged"] = _samples(tr.averaged.t, tr.averaged.p, tr.planar)
        data["contact_time"]["averaged"] = tr.averaged.contact_time
    return data


def contact_notes(tr: Trajectories) -> list[str]:
    notes = []
    for name, t in (
        ("MuJoCo", tr.mujoco.contact_time),
        ("reference", tr.reference.contact_time),
        ("averaged model", None if tr.averaged is None else tr.averaged.contact_time),
    ):
        if t is not None:
            notes.append(f"{name}: spheres touch at t = {t:.2f} (the run stops there)")
    return notes


def plot_models(ax, tr: Trajectories, planar: bool) -> None:
    """Each sphere's curve: MuJoCo solid (wide, light: where the models agree the reference's
    dashes lie on it), reference dashed, averaged dotted (its slow part in the plane). On the
    line, x against t; in the plane, y against x."""

    def xy(t: np.ndarray, p: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        return (p[:, i, 0], p[:, i, 1]) if planar else (t, p[:, i, 0])

    avg = None if tr.averaged is None else (tr.averaged.slow if planar else tr.averaged.p)
    for i, colour in enumerate(COLOURS):
        name = f"sphere {i + 1}" if planar else f"$x_{i + 1}$"
        ax.plot(  # wide and light, so that the reference's dashes on it stay visible
            *xy(tr.mujoco.t, tr.mujoco.centres, i), color=colour, lw=2.4, alpha=0.55,
            label=f"{name} MuJoCo",
        )  # fmt: skip
        ax.plot(
            *xy(tr.reference.t, tr.reference.p, i),
            "--",
            color="k",
            lw=0.6,
            label="reference" if i == 0 else None,
        )
        if avg is not None:
            ax.plot(
                *xy(tr.averaged.t, avg, i),
                ":",
                color="tab:red",
                lw=1.1,
                label=("averaged (slow part)" if planar else "averaged") if i == 0 else None,
            )
    if planar:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x" if planar else "t")
    ax.set_ylabel("y" if planar else "sphere centre x")
    ax.legend(loc="best", fontsize=7)
