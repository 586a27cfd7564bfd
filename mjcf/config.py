"""The configuration of a coupled-sphere model: spheres, internal masses, fluid, numerics.

Plain data (:class:`SystemConfig` and its parts) with the checks that name the offending sphere
or field; :mod:`mjcf.builder` turns a configuration into MJCF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from mjcf.schema import VARIANTS

#: Fraction of the sphere radius taken by the (visual) internal mass; the mass's joint range
#: keeps it inside its sphere: |xi| <= (1 - MASS_RADIUS_FRACTION) * R.
MASS_RADIUS_FRACTION = 0.15

#: Natural frequency of the commanded-mass position servo, as a multiple of 1 / timestep, and its
#: damping ratio. With velocity feed-forward (see :func:`servo_ctrl`) the tracking error is about
#: |xi''| / omega^2, so a smaller timestep stiffens the servo with it (omega h stays 0.25).
SERVO_OMEGA_TIMES_TIMESTEP = 0.25
SERVO_DAMPING_RATIO = 1.0

#: Default timestep (its accuracy against the reference: tests/test_agreement.py).
DEFAULT_TIMESTEP = 5e-4
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4}


@dataclass(frozen=True)
class InternalMassConfig:
    """An internal mass mu on a slider along an inertial axis ("x" for xi, "y" for eta)."""

    mu: float
    axis: str = "x"
    commanded: bool = True
    k: float = 0.0  # spring stiffness of a compliant mass (joint stiffness), Eq. 7
    damping: float = 0.0  # viscous damping of a compliant mass (joint damping)


@dataclass(frozen=True)
class SphereConfig:
    """One fluid sphere: radius R, shell mass m, initial centre, translation axes, internal mass."""

    R: float
    m: float
    position: tuple[float, float]
    mass: InternalMassConfig
    axes: tuple[str, ...] = ("x",)


@dataclass(frozen=True)
class SystemConfig:
    """A whole model: fluid density and coefficient variant, spheres, numerics."""

    name: str
    rho: float
    spheres: tuple[SphereConfig, ...]
    variant: str = "paper"
    timestep: float = DEFAULT_TIMESTEP
    integrator: str = "euler"
    servo_omega: float | None = None  # rad/s; None: SERVO_OMEGA_TIMES_TIMESTEP / timestep

    @property
    def servo_frequency(self) -> float:
        """Natural frequency of the commanded-mass servos (rad/s)."""
        if self.servo_omega is not None:
            return self.servo_omega
        return SERVO_OMEGA_TIMES_TIMESTEP / self.timestep

    def with_sphere(self, index: int, **changes: object) -> SystemConfig:
        """A copy with sphere `index` changed (fields of SphereConfig or, prefixed, of its mass).

        ``with_sphere(1, R=1.5, mass_k=30)`` sets sphere 2's radius and its mass's stiffness.
        """
        sphere = self.spheres[index]
        mass_changes = {k[5:]: v for k, v in changes.items() if k.startswith("mass_")}
        sphere_changes = {k: v for k, v in changes.items() if not k.startswith("mass_")}
        sphere = replace(sphere, mass=replace(sphere.mass, **mass_changes), **sphere_changes)
        spheres = list(self.spheres)
        spheres[index] = sphere
        return replace(self, spheres=tuple(spheres))


def check_config(config: SystemConfig) -> None:
    """Raise ValueError naming the offending sphere or field of `config`."""
    if not (math.isfinite(config.rho) and config.rho > 0):
        raise ValueError(f"{config.name}: fluid density rho must be positive, got {config.rho!r}")
    if config.variant not in VARIANTS:
        raise ValueError(f"{config.name}: unknown variant {config.variant!r}; expected {VARIANTS}")
    if config.integrator not in INTEGRATORS:
        raise ValueError(
            f"{config.name}: integrator {config.integrator!r} is not supported by the fluid "
            f"plugin; expected one of {sorted(INTEGRATORS)}"
        )
    if not config.timestep > 0:
        raise ValueError(f"{config.name}: timestep must be positive, got {config.timestep!r}")
    if not config.servo_frequency > 0:
        raise ValueError(f"{config.name}: servo frequency must be positive")
    for i, s in enumerate(config.spheres, start=1):
        where = f"{config.name}: sphere{i}"
        if not (math.isfinite(s.R) and s.R > 0):
            raise ValueError(f"{where}: radius R must be positive, got {s.R!r}")
        if not s.m >= 0:
            raise ValueError(f"{where}: shell mass m must be >= 0, got {s.m!r}")
        if not s.mass.mu > 0:
            raise ValueError(f"{where}: internal mass mu must be positive, got {s.mass.mu!r}")
        if s.mass.axis not in ("x", "y"):
            raise ValueError(f"{where}: internal-mass axis must be 'x' or 'y', got {s.mass.axis!r}")
        if s.mass.k < 0 or s.mass.damping < 0:
            raise ValueError(f"{where}: spring stiffness and damping must be >= 0")
        if not s.axes or any(a not in ("x", "y") for a in s.axes):
            raise ValueError(f"{where}: translation axes must be a non-empty subset of ('x', 'y')")
    for i, a in enumerate(config.spheres):
        for j in range(i + 1, len(config.spheres)):
            b = config.spheres[j]
            dist = math.dist(a.position, b.position)
            if dist <= a.R + b.R:
                raise ValueError(
                    f"{config.name}: sphere{i + 1} and sphere{j + 1} overlap at start "
                    f"(distance {dist:g} <= R{i + 1} + R{j + 1} = {a.R + b.R:g})"
                )


def sphere_positions(config: SystemConfig) -> np.ndarray:
    """Initial sphere centres of `config`, shape (n, 2)."""
    return np.array([s.position for s in config.spheres], dtype=float)
