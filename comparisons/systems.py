"""Bridge from a model configuration (mjcf.builder) to the independent reference system.

The reference (comparisons.reference) is given the *parameters* of a configuration — rho, R, m,
mu, k, damping, the slider axes and the inputs — never the compiled MuJoCo model, so the two
simulations share the physical description and nothing of the implementation.
"""

from __future__ import annotations

from collections.abc import Mapping

from comparisons.inputs import Input
from comparisons.reference import InternalMass, ReferenceSystem, Sphere
from mjcf.builder import SystemConfig, mass_joint_name

_AXES = {"x": (1.0, 0.0), "y": (0.0, 1.0)}


def reference_system(config: SystemConfig, inputs: Mapping[str, Input]) -> ReferenceSystem:
    """The reference system of `config` with commanded masses driven by `inputs`.

    `inputs` maps commanded joint names ('xi1', 'eta1', ...) to inputs; every commanded mass of
    `config` needs one, and a compliant mass must not have one.
    """
    if len(config.spheres) != 2:
        raise ValueError(
            f"{config.name}: the reference handles two spheres, got {len(config.spheres)}"
        )
    planar = any("y" in s.axes for s in config.spheres)
    spheres = []
    for i, s in enumerate(config.spheres):
        joint = mass_joint_name(config, i)
        if s.mass.commanded and joint not in inputs:
            raise ValueError(f"{config.name}: commanded mass '{joint}' has no input")
        if not s.mass.commanded and joint in inputs:
            raise ValueError(f"{config.name}: '{joint}' is compliant; it takes no input")
        mass = InternalMass(
            mu=s.mass.mu,
            axis=_AXES[s.mass.axis],
            input=inputs.get(joint),
            k=0.0 if s.mass.commanded else s.mass.k,
            c=0.0 if s.mass.commanded else s.mass.damping,
        )
        spheres.append(Sphere(R=s.R, m=s.m, mass=mass))
    unknown = set(inputs) - {mass_joint_name(config, i) for i in range(len(config.spheres))}
    if unknown:
        raise ValueError(f"{config.name}: inputs for unknown joints {sorted(unknown)}")
    return ReferenceSystem(
        rho=config.rho, spheres=tuple(spheres), planar=planar, variant=config.variant
    )


def reference_positions(config: SystemConfig) -> tuple[tuple[float, ...], ...]:
    """Initial sphere centres of `config` in the reference's layout (x, or (x, y) if planar)."""
    planar = any("y" in s.axes for s in config.spheres)
    if planar:
        return tuple(tuple(s.position) for s in config.spheres)
    return tuple(s.position[0] for s in config.spheres)
