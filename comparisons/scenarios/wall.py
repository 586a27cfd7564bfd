"""A sphere near a wall: the slow attraction of an oscillating sphere (issue 11, item 3).

One sphere (R = 1, rho = 1, shell mass m = 1 with its ballast) at centre height h0 = 2.5 R above
the plane wall y = 0 (the fluid's ``walls``: method of images), free to translate on slides along
x (parallel to the wall) and y (normal). An internal mass mu = 2 slides inside it along x (case
``parallel``) or y (case ``normal``), driven by its position servo (the builder's physical
500 rad/s) along xi(t) = a sin(w t), a = 0.5 R, w = 4 pi rad/s. The fast oscillation pumps no
mean momentum, yet the sphere drifts toward the wall. MuJoCo's ``paper`` and ``exact`` variants
are set against an averaged model integrated by SciPy from the wall's M(h) alone (no MuJoCo).

The averaged model (in the spirit of the paper's Eqs. 4 and 10)
--------------------------------------------------------------
By the wall's symmetry the fluid inertia is diagonal, A = diag(A_par(h), A_perp(h)) (isolated
part included), h the centre height. With M_d(h) = m + mu + A_d(h) the total inertia along the
drive direction d and q(t) = mu xi'(t), the Lagrangian is L = 1/2 (m + A_par) x'^2 + 1/2 (m +
A_perp) h'^2 + 1/2 mu |v + xi' e_d|^2 (v = (x', h')), so

- along the drive the momentum P_d = M_d v_d + q obeys P_d' = dL/dx_d: zero along x (the wall
  is infinite), 1/2 A_perp'(h) h'^2 along h. From P = 0 the fast velocity is v_d = -q / M_d;
- normal to the wall, d/dt (M_perp h' + [d = y] q) = dT/dh at fixed velocities
  = 1/2 A_par'(h) x'^2 + 1/2 A_perp'(h) h'^2.

Write h = H + zeta: H slow, zeta the fast excursion (zero for ``parallel``; for ``normal``
M_perp zeta' = -q, zeta = -mu xi / M_perp(H), amplitude zeta_a = mu a / M_perp = 0.19 R).
Averaging over a period at fixed H (<q> = <q zeta> = 0) gives the slow ODE

    d/dt (M_perp(H) H') = 1/2 A_perp'(H) H'^2 + F(H),
    F(H) = 1/2 A_d'(H) <v_d^2> = 1/2 A_d'(H) mu^2 a^2 w^2 / (2 M_d(H)^2)      (leading order)

from H(0) = h0, H'(0) = 0 (the run starts at zero momentum with xi(0) = 0). Equivalently F =
-d/dH [<q^2> / (2 M_d(H))]: the fast kinetic energy at fixed impulse is a potential that falls
toward the wall. Sign: the image raises the inertia near the wall, Lamb's series M_perp/M0 = 1 +
(3/8)(R/h)^3 + ..., M_par/M0 = 1 + (3/16)(R/h)^3 + ... (M0 = (2/3) pi rho R^3), so A_d' < 0 and
F < 0: attraction, for both drive directions (stronger for the normal drive, 3/8 against 3/16).

Errors of the leading order (the first two for ``normal`` only: ``parallel`` has zeta = 0):

- the force. Its O(zeta/h) term 1/2 A_perp'' <zeta v^2> vanishes (sin cos^2 has zero mean);
  expanding A'/M^2 about H to second order gives F (1 + (g'''/g') zeta_a^2 / 8), g = 1/M_perp,
  g'''/g' = 20/h^2 for the h^-3 law: a relative 2.5 (zeta_a/h)^2, 2.4 % at a mean height 2 R;
- the initial state, O(zeta/h). That O(zeta/h) force oscillates as sin cos^2, whose primitive
  (cos^3) does not vanish at t = 0: the slow momentum starts at A_perp'' zeta_a v_a^2 / (6 w)
  toward the wall, not at 0, a drift error (4/3)(A''/A') zeta_a / (w t) = (16/3) zeta_a /
  (h w t): 2 % after 3 periods, 0.5 % after 12;
- the 2w ripple (both cases). F oscillates as cos 2wt about its mean, a height ripple
  -F cos(2wt) / (4 w^2 M_perp) that starts at its extreme: the mean height starts F / (4 w^2
  M_perp) from h0, 1 / (2 (w t)^2) of the drift F t^2 / (2 M_perp) (t the last period's centre):
  2e-3 after 3 periods.

Together at most 5 % (``normal``) and 5e-3 (``parallel``) for runs of >= 3 periods that stay
above 2 R (:data:`LEADING_TOLERANCE`). The ``orbit`` model removes all three. Over the fast orbit
h = H + zeta(phi) (quadrature, every order in zeta/h) it averages the force, F(H) = 1/2
<A_d'(h) q^2 / M_d(h)^2>, and the slow inertia, T_slow = 1/2 <M_perp(h)> H'^2 (the orbit's
spread raises it by 1/2 M_perp'' <zeta^2>); and it starts from the averaged initial state
(:func:`initial_ripple`): momentum -p~(0), height h0 - h~(0) - 1/2 (M'/M) <zeta^2> (p~, h~ the
fast parts that the oscillating force gives momentum and height; the last term is the orbit's
mean above its start, from M_perp zeta' = -q at second order). What it still neglects carries
a further factor A'/M ~ 1e-2 on (zeta_a/h)^2 ~ 6e-3, or (zeta_a/h)^4: 3e-4 allowed
(:data:`ORBIT_TOLERANCE`).

Both models use the stroke MuJoCo executed (the first harmonic fitted to the xi samples; the
servo's lag, about (w/omega)^2 = 6e-4 of the amplitude, would otherwise enter the force twice).
Masses: for ``paper`` the paper's Eqs. 3 and 9 applied to the sphere and its image at d = 2 h,
A_perp = M0 (1 + 3/8 x + 3/64 x^2), A_par = M0 (1 + 3/16 x + 3/64 x^2), x = (R/h)^3 (Lamb's
leading terms plus the paper's d^-6 self term); for ``exact`` the multipole solution
(:func:`hydro_plugin.exact.added_mass`) of the sphere and its image, contracted with the mirror
map and halved, tabulated over h and splined. Measured: the drift of the mean height over the
last period (means over whole periods of equally spaced samples, MuJoCo and models alike).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import rollout
from comparisons.scenarios.result import Metric, Progress, ScenarioResult, save_figure
from hydro_plugin import exact
from mjcf import builder, schema
from mjcf.config import InternalMassConfig, SphereConfig, SystemConfig

R, RHO, SHELL, MU = 1.0, 1.0, 1.0, 2.0
#: Initial centre height above the wall, xi amplitude, drive frequency (rad/s).
H0, AMPLITUDE, DRIVE = 2.5, 0.5, 4.0 * math.pi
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
#: Height grid of the exact table (R) and quadrature points over the fast phase.
TABLE_H = np.linspace(1.2, 3.0, 37)
PHASES = 64
M0 = 2.0 / 3.0 * math.pi * RHO * R**3


@dataclass(frozen=True)
class WallInertia:
    """Fluid inertia of the sphere near the wall (its isolated part included), elementwise in h:
    ``masses(h)`` -> (A_par, A_perp), ``slopes(h)`` -> their h-derivatives."""

    name: str
    masses: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    slopes: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

    def along(self, case: str, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, A_d') along the drive direction of `case`."""
        k = 0 if case == "parallel" else 1
        return self.masses(h)[k], self.slopes(h)[k]


def paper_inertia() -> WallInertia:
    """The paper's Eqs. 3 and 9 for the sphere and its image (d = 2h): Lamb's leading terms
    3/16 and 3/8 of (R/h)^3 plus the d^-6 self term 3/64 (R/h)^6 (module docstring)."""

    def masses(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (R / h) ** 3
        return M0 * (1 + 3 / 16 * x + 3 / 64 * x * x), M0 * (1 + 3 / 8 * x + 3 / 64 * x * x)

    def slopes(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (R / h) ** 3
        return M0 * (-9 / 16 * x - 18 / 64 * x * x) / h, M0 * (-9 / 8 * x - 18 / 64 * x * x) / h

    return WallInertia("paper", masses, slopes)


def image_masses(h: float) -> tuple[float, float]:
    """(A_par, A_perp) of the exact multipole solution with the image: T = 1/2 of the doubled
    system's energy, the image moving as the mirror of the sphere (V' = diag(1, 1, -1) V)."""
    centres = np.array([[0.0, 0.0, h], [0.0, 0.0, -h]])
    A2 = exact.added_mass(centres, np.array([R, R]), RHO).A
    J = np.vstack([np.eye(3), np.diag([1.0, 1.0, -1.0])])
    A = 0.5 * J.T @ A2 @ J
    return float(A[0, 0]), float(A[2, 2])


def exact_inertia() -> WallInertia:
    """:func:`image_masses` on :data:`TABLE_H`, cubic splines and their derivatives."""
    table = np.array([image_masses(h) for h in TABLE_H])
    splines = [CubicSpline(TABLE_H, table[:, k]) for k in range(2)]

    def inside(h: np.ndarray) -> np.ndarray:
        if not np.all((TABLE_H[0] <= h) & (h <= TABLE_H[-1])):
            lo, hi = float(np.min(h)), float(np.max(h))
            raise ValueError(f"heights {lo:g}..{hi:g} leave the exact table "
                             f"[{TABLE_H[0]:g}, {TABLE_H[-1]:g}] (R)")  # fmt: skip
        return h

    def masses(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return splines[0](inside(h)), splines[1](inside(h))

    def slopes(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return splines[0](inside(h), 1), splines[1](inside(h), 1)

    return WallInertia("exact", masses, slopes)


def fast_orbit(inertia: WallInertia, case: str, H: float, a: float) -> tuple[np.ndarray, ...]:
    """Over the fast phase phi = w t (PHASES points): the height h(phi) = H + zeta(phi) and the
    normal force 1/2 A_d'(h) v_d^2 with v_d = -mu xi' / M_d(h) (zeta = 0 for ``parallel``)."""
    phi = 2.0 * math.pi * np.arange(PHASES) / PHASES
    h = np.full(PHASES, H)
    if case == "normal":
        h = H - MU * a * np.sin(phi) / (SHELL + MU + inertia.masses(H)[1])
    A, dA = inertia.along(case, h)
    return h, 0.5 * dA * (MU * a * DRIVE * np.cos(phi) / (SHELL + MU + A)) ** 2


def mean_force(inertia: WallInertia, case: str, H: float, a: float, orbit: bool) -> float:
    """Period-averaged normal force F(H) on the sphere (module docstring) at mean height H and
    xi amplitude a: leading order, or (`orbit`) averaged over the fast orbit by quadrature."""
    if orbit:
        return float(fast_orbit(inertia, case, H, a)[1].mean())
    A, dA = inertia.along(case, H)
    return float(0.5 * dA * 0.5 * (MU * a * DRIVE) ** 2 / (SHELL + MU + A) ** 2)


def initial_ripple(inertia: WallInertia, case: str, a: float) -> tuple[float, float]:
    """(p~(0), h~(0)): the fast parts of the normal momentum and height at t = 0. p~ is the
    zero-mean primitive in time of the oscillating force along the fast orbit at H0, h~ that of
    p~ / M_perp (Fourier series over w t: harmonic k divided by i k w, then again). The run
    starts at zero momentum, so the slow state starts at (H0 - h~(0), -p~(0))."""
    coef = np.fft.rfft(fast_orbit(inertia, case, H0, a)[1])[1:] / PHASES
    k = np.arange(1, len(coef) + 1) * DRIVE
    M = SHELL + MU + float(inertia.masses(H0)[1])
    return float(2.0 * np.real(np.sum(coef / (1j * k)))), float(
        2.0 * np.real(np.sum(-coef / (k * k))) / M
    )


def averaged_height(
    inertia: WallInertia, case: str, t: np.ndarray, a: float, orbit: bool = False
) -> np.ndarray:
    """H(t) of the slow ODE d/dt (M_perp H') = 1/2 A_perp' H'^2 + F(H) on the times `t`: from
    H = H0 at rest (leading order), or (`orbit`) from the averaged initial state."""

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        H, V = y
        if orbit:  # the slow inertia too is the orbit's mean: T_slow = 1/2 <M_perp(h)> H'^2
            h, force = fast_orbit(inertia, case, H, a)
            A_perp, dA_perp = inertia.masses(h)[1].mean(), inertia.slopes(h)[1].mean()
            force = force.mean()
        else:
            A_perp, dA_perp = inertia.masses(H)[1], inertia.slopes(H)[1]
            force = mean_force(inertia, case, H, a, orbit)
        return [V, (force - 0.5 * dA_perp * V * V) / (SHELL + MU + A_perp)]

    start = [H0, 0.0]
    if orbit:
        M, dM = SHELL + MU + inertia.masses(H0)[1], inertia.slopes(H0)[1]
        p0, h0 = initial_ripple(inertia, case, a)
        start = [H0 - h0, -p0 / M]
        if case == "normal":  # the orbit's mean lies -1/2 (M'/M) <zeta^2> above its start
            start[0] -= 0.5 * dM / M * 0.5 * (MU * a / M) ** 2
    sol = solve_ivp(rhs, (0.0, float(t[-1])), start, t_eval=t, rtol=1e-10, atol=1e-12)
    if not sol.success:
        raise RuntimeError(f"averaged model ({inertia.name}, {case}): {sol.message}")
    return sol.y[0]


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
    rows = ["| variant | drive | t (s) | drift MuJoCo (R) | leading | rel. diff | orbit | "
            "rel. diff |", "|---|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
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
        rows.append(f"| {variant} | {case} | {r.t[-1]:g} | {mj:+.6f} | {lead:+.6f} | "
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
        "initial state; comparisons/scenarios/wall.py states the derivation):\n\n"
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
