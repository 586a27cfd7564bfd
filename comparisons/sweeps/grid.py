"""The sweep's grid: scenarios and their parameters, how points are simulated, grid points.

Scenarios: ``line_hold`` (below) and ``mjcf``, any model file driven through one commanded
joint (:mod:`.source`, parameters ``omega`` and ``amplitude``).

Scenario ``line_hold``: ``mjcf.builder.line_compliant``, xi1 = A cos(omega t) commanded, xi2 on a
spring (stiffness ``k``, ``damping``), spheres of radius 2 on the x axis starting at
x0 = (-d0/2, d0/2). Grid parameters (:data:`LINE_HOLD_PARAMETERS`, with their defaults): ``omega``
(input frequency, rad/s), ``k``, ``damping``, ``mu1``, ``mu2`` (internal masses; ``mu2`` sets the
mass ratio), ``d0`` (initial separation) and ``amplitude`` (A). A point is its parameters plus
the :class:`Numerics` ``T``, ``timestep`` and ``integrator``.

:func:`invalid_reason` says why a point cannot be simulated (checked before any rollout, per
point: such a point gets a row with status ``invalid`` and the reason, and the others run).
A negative ``omega`` is the same input as ``|omega|`` (``A cos(omega t)`` is even in omega).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from comparisons.sweeps.source import MJCF_PARAMETERS, PLUGIN_INTEGRATORS, ModelFile
from comparisons.sweeps.source import invalid_reason as _mjcf_invalid_reason
from mjcf import builder

#: line_hold's grid parameters and their defaults (Fig. 4/5-like: mu = 5, k = 45, d0 = 8, A = 1).
LINE_HOLD_PARAMETERS: dict[str, float] = {
    "omega": 3.2,
    "k": 45.0,
    "damping": 0.0,
    "mu1": 5.0,
    "mu2": 5.0,
    "d0": 8.0,
    "amplitude": 1.0,
}
#: Parameters that change the model (the rest change only the control sequence).
MODEL_PARAMETERS = ("k", "damping", "mu1", "mu2", "d0")
SCENARIOS = {"line_hold": LINE_HOLD_PARAMETERS, "mjcf": MJCF_PARAMETERS}

NUMERICS = ("T", "timestep", "integrator")


@dataclass(frozen=True)
class Numerics:
    """How each point is simulated: horizon ``T`` (s), ``timestep`` (s), ``integrator``.

    Euler at ``h = 1e-3`` by default (twice the project's step, at half the cost; the README's
    sweeps section gives its accuracy against smaller steps and the reference). RK4 gains
    nothing here: ``mujoco.rollout`` holds the control over each step, which biases the drift
    in a way that does not shrink with ``h``. ``implementation`` is ignored: it chose the fluid
    callback before the fluid became the model's engine plugin (kept so old calls still work).
    """

    T: float = 30.0
    timestep: float = 1e-3
    integrator: str = "euler"
    implementation: str = "auto"

    def __post_init__(self) -> None:
        object.__setattr__(self, "T", float(self.T))
        object.__setattr__(self, "timestep", float(self.timestep))
        if not (math.isfinite(self.T) and self.T > 0):
            raise ValueError(f"T must be positive, got {self.T!r}")
        if not (math.isfinite(self.timestep) and self.timestep > 0):
            raise ValueError(f"timestep must be positive, got {self.timestep!r}")
        if self.integrator not in PLUGIN_INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(PLUGIN_INTEGRATORS)}")

    @property
    def nstep(self) -> int:
        return int(round(self.T / self.timestep))


def parse_axis(text: str) -> list[float]:
    """``"2:4:41"`` -> 41 values from 2 to 4 (linspace); ``"1,2.5,3"`` -> a list; ``"3.2"``."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"a range is start:stop:count, got {text!r}")
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        if count < 1:
            raise ValueError(f"a range needs at least one value, got {text!r}")
        return [float(v) for v in np.linspace(start, stop, count)]
    return [float(v) for v in text.split(",") if v.strip()]


def points(
    scenario: str = "line_hold", grid: Mapping[str, Sequence[float]] | None = None
) -> list[dict[str, float]]:
    """The grid's points: the product of the given values (others at their defaults)."""
    defaults = parameters(scenario)
    grid = dict(grid or {})
    unknown = set(grid) - set(defaults)
    if unknown:
        raise ValueError(
            f"{scenario} has no parameter(s) {sorted(unknown)}; its parameters: {list(defaults)}"
        )
    axes = {
        name: [float(v) for v in grid.get(name, [default])] for name, default in defaults.items()
    }
    for name, values in axes.items():
        if not values:
            raise ValueError(f"parameter {name} has no values")
    names = list(axes)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*axes.values())]


def parameters(scenario: str) -> dict[str, float]:
    """The grid parameters of `scenario` with their defaults."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {sorted(SCENARIOS)}")
    return SCENARIOS[scenario]


def key(point: Mapping[str, object], numerics: Numerics, scenario: str) -> tuple:
    """A point's identity: its parameters and numerics (a CSV row's, or ``numerics``')."""
    names = list(parameters(scenario))
    return (
        *(_norm(point[n]) for n in names),
        float(point.get("T", numerics.T)),
        float(point.get("timestep", numerics.timestep)),
        str(point.get("integrator", numerics.integrator)),
    )


def _norm(value: object) -> object:
    """A float for keys and comparisons: NaN as the string "nan" (NaN != NaN would never match)."""
    value = float(value)
    return "nan" if math.isnan(value) else value


def invalid_reason(
    point: Mapping[str, float],
    numerics: Numerics,
    scenario: str = "line_hold",
    source: ModelFile | None = None,
) -> str | None:
    """Why `point` cannot be simulated (one line), or None when it can.

    Scenario ``mjcf``: :func:`.source.invalid_reason` for the model file `source`. Scenario
    ``line_hold``:

    Every parameter must be finite; ``k``, ``damping`` >= 0; ``mu1``, ``mu2`` > 0; ``d0`` above
    contact (``d0 > R1 + R2``); ``omega`` nonzero with at least two steps per input period and at
    least two input periods in ``T`` (the drift rate averages over whole periods); the amplitude
    within the commanded mass's joint range (``|A| <= (1 - MASS_RADIUS_FRACTION) R1``: beyond it
    the joint limit would clip the input silently). Then the model's own checks
    (:func:`mjcf.builder.check_config`).
    """
    if scenario == "mjcf":
        if source is None:
            return "the mjcf scenario needs a model file (--model FILE)"
        return _mjcf_invalid_reason(source, point, numerics.timestep, numerics.T)
    names = list(parameters(scenario))
    for name in names:
        if not math.isfinite(float(point[name])):
            return f"{name} = {float(point[name])!r}: every parameter must be finite"
    p = {n: float(point[n]) for n in names}
    default = builder.line_compliant()
    r1, r2 = (s.R for s in default.spheres)
    reach = (1.0 - builder.MASS_RADIUS_FRACTION) * r1
    h, T = numerics.timestep, numerics.T
    checks = (
        (p["k"] < 0, f"k = {p['k']:g} < 0: the spring stiffness must be >= 0"),
        (p["damping"] < 0, f"damping = {p['damping']:g} < 0: the damping must be >= 0"),
        (p["mu1"] <= 0, f"mu1 = {p['mu1']:g}: the internal masses must be > 0"),
        (p["mu2"] <= 0, f"mu2 = {p['mu2']:g}: the internal masses must be > 0"),
        (
            p["d0"] <= r1 + r2,
            f"d0 = {p['d0']:g} <= R1 + R2 = {r1 + r2:g}: the spheres would start in contact",
        ),
        (p["omega"] == 0, "omega = 0: no input period (the drift rate averages over periods)"),
        (
            abs(p["omega"]) * h > math.pi,
            f"omega = {p['omega']:g}: fewer than two timesteps (h = {h:g}) per input period",
        ),
        (
            p["omega"] != 0 and T < 2 * 2 * math.pi / abs(p["omega"]),
            f"T = {T:g} s is shorter than two input periods at omega = {p['omega']:g} "
            "(no drift rate)",
        ),
        (
            abs(p["amplitude"]) > reach,
            f"amplitude = {p['amplitude']:g} is beyond xi1's joint range +-{reach:g}: the joint "
            "limit would clip the input",
        ),
    )
    for bad, reason in checks:
        if bad:
            return reason
    try:
        builder.check_config(line_hold_config(p, numerics))
    except ValueError as exc:
        return str(exc)
    return None


def model_key(point: Mapping[str, float]) -> tuple[float, ...]:
    """The parameters that change the model (points with equal keys share one MjModel; every
    point of the mjcf scenario shares its file's)."""
    return tuple(float(point[n]) for n in MODEL_PARAMETERS if n in point)


def line_hold_config(point: Mapping[str, float], numerics: Numerics) -> builder.SystemConfig:
    """The ``line_compliant`` configuration of a line_hold grid point."""
    d0 = float(point["d0"])
    return builder.line_compliant(
        mu=(float(point["mu1"]), float(point["mu2"])),
        k=float(point["k"]),
        damping=float(point["damping"]),
        x0=(-d0 / 2.0, d0 / 2.0),
        timestep=numerics.timestep,
        integrator=numerics.integrator,
    )


def swept(scenario: str, grid: Mapping[str, Sequence[float]] | None) -> list[str]:
    """The parameters given more than one value, in the scenario's order."""
    return [n for n in parameters(scenario) if len(set((grid or {}).get(n, []))) > 1]
