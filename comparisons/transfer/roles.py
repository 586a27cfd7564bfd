"""Which sphere of a configuration is driven, which is passive, and how the masses move."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjcf.builder import SystemConfig

_UNIT_AXES = {"x": np.array([1.0, 0.0]), "y": np.array([0.0, 1.0])}


@dataclass(frozen=True)
class Roles:
    """Which sphere is driven, which is passive, and how the masses move.

    ``driven``/``passive``: 0-based sphere indices (commanded and compliant mass). ``axis``: the
    common internal-mass axis ("x" or "y"), the velocity component in ``H``. ``along_line``: True
    when that axis is the line of centres (Sec. II, Eq. 4), False when it is perpendicular to it
    (Sec. III.A, Eq. 10).
    """

    driven: int
    passive: int
    axis: str
    along_line: bool


def roles(config: SystemConfig) -> Roles:
    """The :class:`Roles` of a two-sphere configuration with one commanded, one compliant mass."""
    if len(config.spheres) != 2:
        raise ValueError(f"{config.name}: transfer functions need two spheres")
    commanded = [i for i, s in enumerate(config.spheres) if s.mass.commanded]
    if len(commanded) != 1:
        raise ValueError(
            f"{config.name}: need exactly one commanded and one compliant internal mass "
            f"(e.g. builder.line_compliant or builder.perpendicular), got {len(commanded)} "
            "commanded"
        )
    a = commanded[0]
    b = 1 - a
    axis = config.spheres[a].mass.axis
    if config.spheres[b].mass.axis != axis:
        raise ValueError(f"{config.name}: both internal masses must move along the same axis")
    for i in (a, b):
        if axis not in config.spheres[i].axes:
            raise ValueError(f"{config.name}: sphere{i + 1} cannot translate along {axis}")
    pa, pb = (np.asarray(config.spheres[i].position, float) for i in (a, b))
    e = (pb - pa) / np.linalg.norm(pb - pa)
    cos = abs(float(e @ _UNIT_AXES[axis]))
    if abs(cos - 1.0) < 1e-12:
        along = True
    elif cos < 1e-12:
        along = False
    else:
        raise ValueError(
            f"{config.name}: the internal-mass axis must be along or across the line of centres"
        )
    return Roles(driven=a, passive=b, axis=axis, along_line=along)


def with_damping(config: SystemConfig, damping: float | None) -> SystemConfig:
    if damping is None:
        return config
    if not (math.isfinite(damping) and damping >= 0):
        raise ValueError(f"damping must be finite and >= 0, got {damping!r}")
    return config.with_sphere(roles(config).passive, mass_damping=float(damping))
