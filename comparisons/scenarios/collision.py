"""Scenario (b) of issue 10: a head-on elastic collision of unequal spheres in the fluid.

Two spheres (R = 2 and 1, rho = 1, shell masses 1) on x slides approach each other, collide
through undamped frictionless MuJoCo contact and part. Through the overlap the fluid's
coefficients are held at contact, so the contact is the impulsive elastic one with the inertia
Mc of Eq. 3 at d = R1 + R2; :mod:`comparisons.scenarios.collision_physics` states this and holds
the model, Mc, the elastic map and the independent reference. This module runs MuJoCo with its
steps landed on the contact's start and end and measures, draws and reports.

Event location: at a fixed step, RK4 loses its order at the steps that cross d = R1 + R2 (the
fluid's dA/dd jumps there to zero, and the contact's regularised force starts with a jump), and
the total momentum (1, 1).Mc(q) v jumps there by O(h |dA/dt v|) (the fixed-step run, reported
next to it, shows 1e-5 of |p| at h = 1e-4). The run therefore redoes the step that would
cross with a shorter ``opt.timestep`` (regula falsi) so that it ends CROSSING = 1e-11 short of
d = R1 + R2, every stage of it on one side, and then takes one step of 2 CROSSING / |d'| across;
that step's error is its length times the jump. MuJoCo's solver runs to ``opt.tolerance =
1e-14`` (:data:`comparisons.scenarios.mechanisms.SOLVER_TOLERANCE` says why).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from comparisons.scenarios.collision_physics import (
    GAP,
    RADII,
    RHO,
    SHELLS,
    STIFFNESS,
    TIMESTEP,
    V0,
    collision_model,
    contact_distance,
    contact_inertia,
    elastic,
    reference_collision,
)
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from hydro_plugin.state import linear_momentum

MIN_GAP = 1.0
#: A located step ends within this distance of its event; the steps into and out of the contact
#: end CROSSING short of d = R1 + R2 (RK4's last stage lies within about h^3 |d'''| of it).
EVENT_TOLERANCE = 1e-13
CROSSING = 1e-11
#: Samples of momentum every this many steps away from the contact (every step in it).
SAMPLE_EVERY = 200
MOMENTUM_TOLERANCE = 1e-8
VELOCITY_TOLERANCE = 0.01
APPROACH_TOLERANCE = 1e-6
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass
class CollisionRun:
    """MuJoCo samples (t, x, v, total momentum along x) and the located events' states."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    touch: tuple[float, np.ndarray, np.ndarray] | None  # (t, x, v) at first touch
    separate: tuple[float, np.ndarray, np.ndarray] | None
    back: tuple[float, np.ndarray, np.ndarray] | None  # back at the starting distance

    @property
    def momentum_change(self) -> float:
        return float(np.abs(self.p - self.p[0]).max() / abs(self.p[0]))


def _gap(data: mujoco.MjData, distance: float) -> float:
    """Distance between the centres (qpos of the slides is the centre's x) less `distance`."""
    return float(data.qpos[1] - data.qpos[0] - distance)


def step_onto(model, data, event, buffer: np.ndarray, tolerance: float = EVENT_TOLERANCE) -> bool:
    """One mj_step; if ``event(data)`` changes sign over it, redo it from the saved state with
    the shorter timestep (regula falsi, Illinois) that ends where |event| <= `tolerance`.
    True when it did."""
    h = model.opt.timestep
    mujoco.mj_getState(model, data, buffer, _STATE)
    g0 = event(data)
    mujoco.mj_step(model, data)
    g1 = event(data)
    if abs(g0) <= tolerance or np.sign(g1) == np.sign(g0):  # (a step from a landing)
        return False
    lo, g_lo, hi, g_hi, side = 0.0, g0, h, g1, 0
    try:
        for _ in range(60):
            s = hi - g_hi * (hi - lo) / (g_hi - g_lo)
            mujoco.mj_setState(model, data, buffer, _STATE)
            model.opt.timestep = s
            mujoco.mj_step(model, data)
            g = event(data)
            if abs(g) <= tolerance:
                return True
            if np.sign(g) == np.sign(g_hi):
                hi, g_hi = s, g
                g_lo = g_lo / 2 if side == -1 else g_lo
                side = -1
            else:
                lo, g_lo = s, g
                g_hi = g_hi / 2 if side == 1 else g_hi
                side = 1
        raise RuntimeError(f"event not located at t = {data.time:.6g} (gap {g:.3g})")
    finally:
        model.opt.timestep = h


def _cross(model: mujoco.MjModel, data: mujoco.MjData, inward: bool) -> None:
    """From CROSSING outside (`inward`) or inside the contact distance, one step of
    2 CROSSING / |d'| that carries the state across it to about CROSSING on the other side."""
    h = model.opt.timestep
    model.opt.timestep = 2.0 * CROSSING / abs(float(data.qvel[1] - data.qvel[0]))
    try:
        mujoco.mj_step(model, data)
    finally:
        model.opt.timestep = h
    if (_gap(data, contact_distance()) < 0) != inward:
        raise RuntimeError(f"the crossing step at t = {data.time:.9g} did not cross the contact")


def run_collision(gap: float = GAP, locate: bool = True, progress: Progress = None) -> CollisionRun:
    """From `gap` at velocities V0 to first touch, through the contact, and back out to the
    starting distance. With `locate`, a step lands CROSSING before each crossing of
    d = R1 + R2 (every stage of it on one side) and a step of about 2 CROSSING / |d'| takes the
    state across (its error is of that length times the jump of the forces); a step lands on
    the return to the starting distance too. Without, every step is TIMESTEP long."""
    model = collision_model(gap)
    data = mujoco.MjData(model)
    data.qvel[:] = V0
    mujoco.mj_forward(model, data)
    d_contact = contact_distance()
    d0 = float(data.qpos[1] - data.qpos[0])
    buffer = np.empty(mujoco.mj_stateSize(model, _STATE))
    rows = [(0.0, *data.qpos, *data.qvel, linear_momentum(model, data)[0])]

    def sample() -> None:
        rows.append((data.time, *data.qpos, *data.qvel, linear_momentum(model, data)[0]))

    events: dict[str, tuple[float, np.ndarray, np.ndarray]] = {}
    targets = {"approach": d_contact + CROSSING, "contact": d_contact - CROSSING, "separating": d0}
    phase, steps = "approach", 0
    limit = int(4 * (d0 - d_contact) / abs(V0[1] - V0[0]) / model.opt.timestep) + 1000
    while phase != "done" and steps < limit:
        if locate:
            event = functools.partial(_gap, distance=targets[phase])
            crossed = step_onto(model, data, event, buffer)
        else:
            mujoco.mj_step(model, data)
            g = _gap(data, d_contact)
            crossed = (
                (phase == "approach" and g < 0)
                or (phase == "contact" and g > 0)
                or (phase == "separating" and _gap(data, d0) >= 0)
            )
        steps += 1
        if crossed:
            events[phase] = (float(data.time), data.qpos.copy(), data.qvel.copy())
            if locate and phase != "separating":
                sample()
                _cross(model, data, inward=phase == "approach")
            phase = {"approach": "contact", "contact": "separating", "separating": "done"}[phase]
        if crossed or phase == "contact" or steps % SAMPLE_EVERY == 0:
            sample()
        if progress is not None and steps % 5000 == 0:
            progress(min(steps / (limit / 2), 1.0))
    if phase != "done":
        raise RuntimeError(f"the collision run did not finish within {steps} steps ({phase})")
    a = np.array(rows)
    return CollisionRun(
        t=a[:, 0], x=a[:, 1:3], v=a[:, 3:5], p=a[:, 5],
        touch=events.get("approach"), separate=events.get("contact"),
        back=events.get("separating"),
    )  # fmt: skip


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - b) / np.linalg.norm(b))


def collision_scenario(out: Path, progress: Progress = None, horizon: float = 1) -> ScenarioResult:
    """(b) Head-on elastic collision of unequal spheres: momentum, velocities vs elastic."""
    gap = max(GAP * horizon, MIN_GAP)  # a shorter approach and separation

    def part(lo: float, hi: float) -> Progress:
        return None if progress is None else (lambda f: progress(lo + (hi - lo) * f))

    run = run_collision(gap, True, part(0.0, 0.5))
    fixed = run_collision(gap, False, part(0.5, 0.8))
    model = collision_model(gap)
    ref = reference_collision(model)
    if progress is not None:
        progress(1.0)
    Mc = contact_inertia()
    t_in, _, v_minus = run.touch
    t_out, _, v_plus = run.separate
    predicted = elastic(v_minus)
    rel_elastic = _relative(v_plus, predicted)
    rel_approach = _relative(v_minus, ref.touch[2])
    rel_back = _relative(run.back[2], ref.back[2])
    energy = (v_plus @ Mc @ v_plus - v_minus @ Mc @ v_minus) / (v_minus @ Mc @ v_minus)
    in_contact = (run.t > t_in) & (run.t < t_out)
    overlap = float(contact_distance() - (run.x[in_contact, 1] - run.x[in_contact, 0]).min())
    figure = _figure(out, run, fixed, ref, predicted)
    notes = [
        f"Spheres R = {RADII[0]:g} and {RADII[1]:g} (rho = {RHO:g}, shells {SHELLS[0]:g}, no "
        f"internal masses) start {gap:g} apart (surface to surface) at v = {V0}; contact "
        f"solref = (-{STIFFNESS:.0e}, 0) (undamped), condim 1; MuJoCo RK4 at h = {TIMESTEP:g} "
        f"with a step landed on each crossing of d = R1 + R2. First touch at t = {t_in:.5f}, "
        f"separation {1e3 * (t_out - t_in):.2f} ms later (deepest overlap {overlap:.2e}).",
        f"Velocities at first touch v- = ({v_minus[0]:.6f}, {v_minus[1]:.6f}) (the reference: "
        f"relative difference {rel_approach:.1e}); at separation MuJoCo gives v+ = "
        f"({v_plus[0]:.6f}, {v_plus[1]:.6f}), the impulsive elastic solution with the "
        f"contact inertia Mc = [[{Mc[0, 0]:.4f}, {Mc[0, 1]:.4f}], [{Mc[1, 0]:.4f}, "
        f"{Mc[1, 1]:.4f}]] (Eq. 3 at d = {contact_distance():g}) gives ({predicted[0]:.6f}, "
        f"{predicted[1]:.6f}): relative difference {rel_elastic:.1e}. Kinetic energy "
        f"1/2 v.Mc v changes by {energy:.1e} (relative) through the contact.",
        f"Back at the starting distance, MuJoCo's velocities differ from the reference's (its "
        f"approach, the elastic map at touch, its separation) by {rel_back:.1e} (relative).",
        f"Total linear momentum (bodies plus fluid impulse) changes by at most "
        f"{run.momentum_change:.1e} of |p| = {abs(run.p[0]):.4g} over the run. With fixed steps "
        f"(no step landed on the contact's start and end) it jumps at the two steps that cross "
        f"d = R1 + R2, where dA/dd jumps to zero and RK4 loses its order: "
        f"{fixed.momentum_change:.1e} of |p| at the same h.",
    ]
    return ScenarioResult(
        name="collision",
        title="(b) Head-on elastic collision of unequal spheres",
        metrics={
            "momentum": Metric(
                run.momentum_change, MOMENTUM_TOLERANCE,
                "max |p - p(0)| / |p| (RK4, steps landed on contact)", len(run.t) - 1
            ),
            "elastic_velocities": Metric(
                rel_elastic, VELOCITY_TOLERANCE,
                "velocities at separation vs impulsive elastic solution (Mc at "
                "contact), relative"
            ),
            "approach": Metric(
                rel_approach, APPROACH_TOLERANCE,
                "velocities at first touch vs reference, relative"
            ),
            "outgoing": Metric(
                rel_back, VELOCITY_TOLERANCE,
                "velocities back at the starting distance vs reference + elastic "
                "map, relative"
            ),
        },  # fmt: skip
        figure=figure,
        data={
            "parameters": dict(
                R=list(RADII), rho=RHO, shells=list(SHELLS), v0=list(V0), gap=gap,
                stiffness=STIFFNESS, timestep=TIMESTEP, integrator="rk4"
            ),  # fmt: skip
            "touch": {"t": t_in, "v": v_minus.tolist(), "reference_v": ref.touch[2].tolist()},
            "separation": {"t": t_out, "v": v_plus.tolist(), "elastic": predicted.tolist()},
            "contact_inertia": Mc.tolist(),
            "momentum_change": {"located": run.momentum_change, "fixed": fixed.momentum_change},
        },
        notes=notes,
    )


def _figure(out: Path, run: CollisionRun, fixed: CollisionRun, ref, predicted) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    t_in, t_out = run.touch[0], run.separate[0]
    shift = t_out - t_in  # the reference's contact is instantaneous
    t_ref_in = np.linspace(0.0, ref.touch[0], 400)
    t_ref_out = np.linspace(ref.touch[0], ref.back[0], 400)
    ax = axes[0, 0]
    for i, colour in enumerate(("tab:blue", "tab:orange")):
        ax.plot(run.t, run.v[:, i], color=colour, lw=1.0, label=f"$v_{i + 1}$ MuJoCo")
        ax.plot(t_ref_in, ref.approach(t_ref_in)[2 + i], "--", color="k", lw=0.7,
                label="reference (+ elastic map)" if i == 0 else None)  # fmt: skip
        ax.plot(t_ref_out + shift, ref.separation(t_ref_out)[2 + i], "--", color="k", lw=0.7)
        ax.plot([t_out], [predicted[i]], "o", mfc="none", color="tab:red",
                label="elastic solution at separation" if i == 0 else None)  # fmt: skip
    ax.set_xlabel("t")
    ax.set_ylabel("sphere velocity")
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    ax.plot(run.t, run.x[:, 1] - run.x[:, 0], color="tab:green")
    ax.axhline(contact_distance(), color="grey", ls=":", lw=0.8)
    ax.set_xlabel("t")
    ax.set_ylabel("separation d")
    window = (run.t >= t_in) & (run.t <= t_out)  # every step of the contact is sampled
    ax = axes[1, 0]
    ms = 1e3 * (run.t[window] - t_in)
    for i, colour in enumerate(("tab:blue", "tab:orange")):
        ax.plot(ms, run.v[window, i], ".-", color=colour, ms=2, lw=0.8)
        ax.axhline(predicted[i], color="tab:red", ls=":", lw=0.8)
    twin = ax.twinx()
    twin.plot(ms, contact_distance() - (run.x[window, 1] - run.x[window, 0]), color="tab:green",
              lw=0.8)  # fmt: skip
    twin.set_ylabel("overlap R1 + R2 - d", color="tab:green")
    ax.set_xlabel("ms after first touch")
    ax.set_ylabel("velocity (dotted: elastic solution)")
    ax = axes[1, 1]
    floor = 1e-17
    for r, label, colour in ((run, "steps landed on contact", "tab:purple"),
                             (fixed, "fixed steps", "tab:grey")):  # fmt: skip
        ax.semilogy(r.t, np.abs(r.p - r.p[0]) / abs(r.p[0]) + floor, color=colour, lw=0.8,
                    label=label)  # fmt: skip
    ax.axhline(MOMENTUM_TOLERANCE, color="tab:red", ls="-.", lw=0.6,
               label="tolerance (of the run with steps landed on contact)")  # fmt: skip
    ax.set_xlabel("t")
    ax.set_ylabel("|p - p(0)| / |p|")
    ax.legend(fontsize=7)
    fig.suptitle(f"Elastic collision in the fluid (RK4, h = {TIMESTEP:g})")
    return save_figure(fig, out / "collision.png")
