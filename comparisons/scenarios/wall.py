"""A sphere near a wall: the slow attraction of an oscillating sphere (issue 11, item 3).

One sphere (R = 1, rho = 1, shell mass m = 1 with its ballast) at centre height h0 = 2.5 R above
the plane wall y = 0 (the fluid's ``walls``: method of images), free to translate on slides along
x (parallel to the wall) and y (normal). An internal mass mu = 2 slides inside it along x (case
``parallel``) or y (case ``normal``), driven by its position servo (the builder's physical
500 rad/s) along xi(t) = a sin(w t), a = 0.5 R, w = 4 pi rad/s. The fast oscillation pumps no
mean momentum, yet the sphere drifts toward the wall. MuJoCo's ``paper`` and ``exact`` variants
are set against an averaged model integrated by SciPy from the wall's M(h) alone (no MuJoCo).

The averaged model, its derivation and its error budget are in
:mod:`comparisons.scenarios.wall_averaging`: the slow ODE d/dt (M_perp(H) H') = 1/2
A_perp'(H) H'^2 + F(H), F = 1/2 A_d'(H) <v_d^2> < 0 (attraction), at leading order and
averaged over the fast orbit. This module runs MuJoCo and draws, measures and reports.

Both models use the stroke MuJoCo executed (the first harmonic fitted to the xi samples; the
servo's lag, about (w/omega)^2 = 6e-4 of the amplitude, would otherwise enter the force twice).
Measured: the drift of the mean height over the last period (means over whole periods of
equally spaced samples, MuJoCo and models alike), within :data:`LEADING_TOLERANCE` of the
leading order and :data:`ORBIT_TOLERANCE` of the orbit model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import rollout
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from comparisons.scenarios.wall_averaging import (
    AMPLITUDE,
    DRIVE,
    H0,
    M0,
    MU,
    RHO,
    SHELL,
    R,
    WallInertia,
    averaged_height,
    exact_inertia,
    image_masses,
    paper_inertia,
)
from mjcf import builder, schema
from mjcf.config import InternalMassConfig, SphereConfig, SystemConfig

PERIOD = 2.0 * math.pi / DRIVE
#: Steps and samples per drive period (h = 1e-3 s, RK4; samples: a divisor of the steps).
STEPS_PER_PERIOD, SAMPLES_PER_PERIOD = 500, 25
#: Case: (axis of the internal mass, its joint, periods at horizon 1). A horizon never runs
#: fewer than MIN_PERIODS (the leading order's initial-state error grows as 1/t).
CASES = {"parallel": ("x", "xi1", 20), "normal": ("y", "eta1", 12)}
MIN_PERIODS = 3
VARIANTS = ("paper", "exact")
#: Relative drift error allowed to the leading-order and the orbit-averaged models (docstring).
LEADING_TOLERANCE = {"parallel": 5e-3, "normal": 5e-2}
ORBIT_TOLERANCE = 3e-4
#: What the leading order neglects, by case (module docstring).
LEADING_ERRORS = {
    "parallel": "the 2w ripple's start, 1/(2 (w t)^2)",
    "normal": "its O(zeta/h) initial state, O((zeta/h)^2) force and the 2w ripple's start",
}
#: The drift must be toward the wall by at least this fraction of the predicted one.
DIRECTION_FRACTION = 0.5


def wall_model(variant: str, case: str) -> mujoco.MjModel:
    """The sphere at (0, H0) on x and y slides, its internal mass along the case's axis, and
    the wall: the plane geom "wall" through the origin with normal +y (no contact)."""
    axis = CASES[case][0]
    sphere = SphereConfig(R=R, m=SHELL, position=(0.0, H0), mass=InternalMassConfig(MU, axis=axis),
                          axes=("x", "y"))  # fmt: skip
    config = SystemConfig(name=f"wall_{case}", rho=RHO, spheres=(sphere,), variant=variant,
                          timestep=PERIOD / STEPS_PER_PERIOD, integrator="rk4")  # fmt: skip
    spec = builder.build_spec(config)
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, np.array([0.0, 1.0, 0.0]))
    spec.worldbody.add_geom(name="wall", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 1],
                            quat=quat, contype=0, conaffinity=0)  # fmt: skip
    plugin = spec.plugins[0]
    plugin.config = {**plugin.config, schema.WALLS: "wall"}
    return spec.compile()


def drive() -> Sinusoid:
    """xi(t) = a sin(w t)."""
    return Sinusoid(AMPLITUDE, DRIVE, -math.pi / 2)


def executed_amplitude(t: np.ndarray, xi: np.ndarray) -> float:
    """Amplitude of the first harmonic of xi(t) (least squares, from the second period on)."""
    keep = t >= PERIOD
    basis = np.column_stack([np.sin(DRIVE * t), np.cos(DRIVE * t), np.ones_like(t)])[keep]
    s, c, _ = np.linalg.lstsq(basis, xi[keep], rcond=None)[0]
    return float(math.hypot(s, c))


def period_means(values: np.ndarray) -> np.ndarray:
    """Means over whole periods of samples taken SAMPLES_PER_PERIOD times a period from t = 0."""
    n = (len(values) - 1) // SAMPLES_PER_PERIOD
    return values[: n * SAMPLES_PER_PERIOD].reshape(n, SAMPLES_PER_PERIOD).mean(axis=1)


@dataclass
class WallRun:
    """One MuJoCo run (height h at the samples t) and its averaged models on the same samples;
    ``amplitude``: the executed xi amplitude the models use."""

    variant: str
    case: str
    t: np.ndarray
    h: np.ndarray
    amplitude: float
    leading: np.ndarray
    orbit: np.ndarray

    @staticmethod
    def drift(values: np.ndarray) -> float:
        """Mean height over the last whole period, less H0."""
        return float(period_means(values)[-1] - H0)

    def error(self, model: np.ndarray) -> float:
        """|MuJoCo's drift - the model's| / |the model's|."""
        return abs(self.drift(self.h) - self.drift(model)) / abs(self.drift(model))


def run_case(inertia: WallInertia, case: str, periods: int, progress: Progress = None) -> WallRun:
    """MuJoCo run of `case` with variant ``inertia.name`` over `periods` drive periods, and the
    leading-order and orbit-averaged heights on its samples."""
    model = wall_model(inertia.name, case)
    joint = CASES[case][1]
    every = STEPS_PER_PERIOD // SAMPLES_PER_PERIOD
    run = rollout(model, {joint: drive()}, periods * PERIOD, sample_every=every, progress=progress)
    h = run.joint("y1")
    if len(h) != periods * SAMPLES_PER_PERIOD + 1:
        raise RuntimeError(f"wall {case} ({inertia.name}): run stopped at t = {run.t[-1]:g}")
    a = executed_amplitude(run.t, run.joint(joint))
    return WallRun(inertia.name, case, run.t, h, a,
                   averaged_height(inertia, case, run.t, a),
                   averaged_height(inertia, case, run.t, a, orbit=True))  # fmt: skip


def _figure(runs: dict[tuple[str, str], WallRun], out: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex="col")
    colours = {"paper": "C0", "exact": "C3"}
    for col, case in enumerate(CASES):
        top, bottom = axes[0, col], axes[1, col]
        for variant in VARIANTS:
            r, c = runs[variant, case], colours[variant]
            top.plot(r.t, r.h, "-", color=c, lw=0.6, label=f"MuJoCo {variant}")
            top.plot(r.t, r.leading, ":", color=c, lw=1.6, label=f"averaged, leading ({variant})")
            top.plot(r.t, r.orbit, "-.", color="k" if variant == "exact" else "0.5", lw=0.8,
                     label=f"averaged, orbit ({variant})")  # fmt: skip
            mid = (np.arange(len(period_means(r.h))) + 0.5) * PERIOD
            for model, style, name in ((r.leading, ":", "leading"), (r.orbit, "-.", "orbit")):
                gap = np.abs(period_means(r.h) - period_means(model))
                bottom.semilogy(mid, gap, style, color=c, marker=".",
                                label=f"{variant}: MuJoCo - {name}")  # fmt: skip
        top.set_title(f"drive {case} to the wall: centre height (R)")
        top.set_ylabel("h / R")
        top.grid(alpha=0.3)
        top.legend(fontsize=7)
        bottom.set_xlabel("t (s)")
        bottom.set_ylabel("|period mean of h: MuJoCo - averaged| (R)")
        bottom.grid(alpha=0.3, which="both")
        bottom.legend(fontsize=7)
    fig.suptitle("Oscillating sphere near a wall: slow attraction, MuJoCo vs the averaged model")
    return save_figure(fig, out / "wall.png")


def _inertia_table() -> list[str]:
    rows = ["| h / R | Lamb 3/8 x | paper | exact | Lamb 3/16 x | paper | exact |",
            "|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    paper = paper_inertia()
    for h in (1.2, 1.5, 2.0, 2.5):
        x = (R / h) ** 3
        pp, pn = (float(v) / M0 - 1 for v in paper.masses(h))
        ep, en = (v / M0 - 1 for v in image_masses(h))
        rows.append(f"| {h:g} | {3 / 8 * x:.5f} | {pn:.5f} | {en:.5f} | {3 / 16 * x:.5f} | "
                    f"{pp:.5f} | {ep:.5f} |")  # fmt: skip
    return rows


def wall_scenario(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """A sphere near a wall: the drift of an oscillating sphere toward it, against averaging."""
    inertias = {"paper": paper_inertia(), "exact": exact_inertia()}
    runs: dict[tuple[str, str], WallRun] = {}
    jobs = [(v, c) for v in VARIANTS for c in CASES]
    for k, (variant, case) in enumerate(jobs):
        periods = max(MIN_PERIODS, round(CASES[case][2] * horizon))

        def part(f: float, k: int = k) -> None:
            if progress is not None:
                progress((k + f) / len(jobs))

        runs[variant, case] = run_case(inertias[variant], case, periods, part)
    figure = _figure(runs, out)
    metrics: dict[str, Metric] = {}
    rows = ["| variant | drive | mean height over t (s) | drift MuJoCo (R) | leading | rel. diff "
            "| orbit | rel. diff |", "|---|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    period = PERIOD  # the drift is the mean height over the last period
    for (variant, case), r in runs.items():
        lead, orbit, mj = r.drift(r.leading), r.drift(r.orbit), r.drift(r.h)
        key = f"{variant}_{case}"
        metrics[f"{key}_toward_wall"] = Metric(
            mj / abs(lead), -DIRECTION_FRACTION,
            f"{variant}, drive {case}: MuJoCo's drift of the mean height over "
            f"{r.t[-1]:g} s over the leading-order averaged drift's magnitude (negative: "
            "toward the wall)",
        )  # fmt: skip
        metrics[f"{key}_drift_leading"] = Metric(
            r.error(r.leading), LEADING_TOLERANCE[case],
            f"{variant}, drive {case}: drift, MuJoCo vs the leading-order averaged model, "
            f"relative ({LEADING_ERRORS[case]})",
        )  # fmt: skip
        metrics[f"{key}_drift_orbit"] = Metric(
            r.error(r.orbit), ORBIT_TOLERANCE,
            f"{variant}, drive {case}: drift, MuJoCo vs the orbit-averaged model, relative",
        )  # fmt: skip
        rows.append(f"| {variant} | {case} | {r.t[-1] - period:g} to {r.t[-1]:g} | {mj:+.6f} | "
                    f"{lead:+.6f} | "
                    f"{(mj - lead) / abs(lead):+.2e} | {orbit:+.6f} | "
                    f"{(mj - orbit) / abs(orbit):+.2e} |")  # fmt: skip
    amp = runs["paper", "normal"].amplitude / AMPLITUDE - 1.0
    zeta_a = MU * AMPLITUDE / (SHELL + MU + float(inertias["paper"].masses(H0)[1]))
    drift = {key: r.drift(r.h) for key, r in runs.items()}
    shift = {c: drift["exact", c] / drift["paper", c] - 1.0 for c in CASES}
    notes = [
        f"One sphere (R = {R:g}, rho = {RHO:g}, shell {SHELL:g}, internal mass mu = {MU:g} on a "
        f"500 rad/s servo, xi = {AMPLITUDE:g} sin({DRIVE / math.pi:g} pi t)) starts at rest "
        f"(zero momentum) {H0:g} R from a plane wall (fluid key '{schema.WALLS}', method of "
        "images), free on slides parallel and normal to it. The period-averaged normal force is "
        "F = <dT/dh> at fixed velocities = 1/2 A_d'(h) <v_d^2> < 0: the wall raises the added "
        "mass (the image), the fast kinetic energy at fixed impulse falls toward it, and the "
        "sphere is attracted, more strongly when it oscillates normal to the wall (3/8 against "
        "3/16 in Lamb's series). MuJoCo's drift of the mean height against the slow ODE of the "
        "averaged model (leading order, and averaged over the fast orbit with the averaged "
        "initial state; comparisons/scenarios/wall_averaging.py states the derivation):\n\n"
        + "\n".join(f"  {row}" for row in rows),
        f"The normal drive's fast excursion is zeta_a = mu a / M_perp = {zeta_a:.3f} R. The "
        "leading order's error there is O(zeta/h) through the initial state (the slow momentum "
        "starts at A'' zeta_a v_a^2 / (6 w), not 0) plus 2.5 (zeta_a/h)^2 in the force; for "
        "both drives the mean height also starts off by the 2w ripple, 1 / (2 (w t)^2) of the "
        "drift (all that is left for the parallel drive, which has no normal excursion). The "
        "orbit model (force and slow inertia averaged over the fast orbit, averaged initial "
        "state) removes these and agrees with MuJoCo to the neglected (A'/M)(zeta/h)^2 terms. "
        f"The models use the executed stroke (servo amplitude error {amp:+.1e}, about "
        "(w/omega)^2).",
        f"The exact coefficients change the drift by {100 * shift['parallel']:+.1f} % (parallel)"
        f" and {100 * shift['normal']:+.1f} % (normal) against the paper's series with the "
        "image: the paper's self term beta = alpha (Eq. 9) overstates the parallel excess. The "
        "wall's added mass beyond the isolated one, in units of (2/3) pi rho R^3 (normal: "
        "Lamb 3/8 x, paper, exact; parallel: Lamb 3/16 x, paper, exact; x = (R/h)^3):"
        "\n\n" + "\n".join(f"  {row}" for row in _inertia_table()),
    ]
    data = {
        f"{variant}_{case}": {
            "t": r.t[::SAMPLES_PER_PERIOD].tolist(),
            "h": r.h[::SAMPLES_PER_PERIOD].tolist(),
            "period_mean_h": period_means(r.h).tolist(),
            "period_mean_leading": period_means(r.leading).tolist(),
            "period_mean_orbit": period_means(r.orbit).tolist(),
            "drift": {"mujoco": r.drift(r.h), "leading": r.drift(r.leading),
                      "orbit": r.drift(r.orbit)},  # fmt: skip
            "executed_amplitude": r.amplitude,
        }
        for (variant, case), r in runs.items()
    }
    data["parameters"] = {"R": R, "rho": RHO, "shell": SHELL, "mu": MU, "h0": H0,
                          "amplitude": AMPLITUDE, "omega": DRIVE,
                          "timestep": PERIOD / STEPS_PER_PERIOD, "integrator": "rk4"}  # fmt: skip
    return ScenarioResult(
        name="wall",
        title="Sphere near a wall - the attraction of an oscillating sphere",
        metrics=metrics,
        figure=figure,
        data=data,
        notes=notes,
    )
