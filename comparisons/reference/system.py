"""The reference's system description: two spheres, their internal masses, and validation.

Parameters only (no MuJoCo, no physics); :mod:`comparisons.systems` builds them from a
:class:`mjcf.builder.SystemConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from comparisons.inputs import Input
from comparisons.reference.coefficients import Coefficients, coefficients_for

VARIANTS = ("paper", "lamb", "exact")
#: Variants whose equations the symbolic path (:mod:`.derivation`) derives with sympy.
SYMBOLIC_VARIANTS = ("paper", "lamb")
_UNIT_TOL = 1e-12


@dataclass(frozen=True)
class InternalMass:
    """The internal mass of one sphere (Eq. 5 / Eq. 15, spring of Eq. 7).

    ``mu``: the point mass. ``axis``: the fixed inertial unit direction of its slider (must be
    ``(1, 0)`` in line systems). ``input``: the commanded displacement ``s(t)`` from the sphere
    centre; ``None`` makes the mass compliant, held by a spring of stiffness ``k`` (Eq. 7) with
    viscous damping ``c``. ``k`` and ``c`` must be zero for a commanded mass.
    """

    mu: float
    axis: tuple[float, float] = (1.0, 0.0)
    input: Input | None = None
    k: float = 0.0
    c: float = 0.0

    @property
    def commanded(self) -> bool:
        """True when ``s(t)`` is prescribed by ``input``."""
        return self.input is not None


@dataclass(frozen=True)
class Sphere:
    """A rigid hollow sphere: radius ``R``, shell mass ``m`` and its internal mass."""

    R: float
    m: float
    mass: InternalMass


@dataclass(frozen=True)
class ReferenceSystem:
    """Two spheres in an ideal fluid of density ``rho``.

    ``planar=False``: line model (Eq. 3 + Eq. 5 + Eq. 7). ``planar=True``: planar model
    (Eq. 12 + Eq. 15 generalized to any inertial axis). ``variant``: ``"paper"`` (the ``M_i`` of
    Eq. 3 in ``T_y`` too) or ``"lamb"`` (self term ``1 + (3/4) R1^3 R2^3/d^6`` in ``T_y``), both
    derived symbolically, or ``"exact"`` (the converged coefficients of
    :mod:`comparisons.reference.coefficients`, through the numeric path of :mod:`.numeric`).
    ``coefficients``: any :class:`~comparisons.reference.coefficients.Coefficients` object; when
    given it replaces the variant's coefficient functions and the numeric path is used (with
    ``PAPER`` or ``LAMB`` it reproduces the symbolic path to round-off).
    """

    rho: float
    spheres: tuple[Sphere, Sphere]
    planar: bool
    variant: str = "paper"
    coefficients: Coefficients | None = None

    def __post_init__(self) -> None:
        _validate_system(self)

    @property
    def dim(self) -> int:
        """Spatial dimension of a sphere position: 1 (line) or 2 (planar)."""
        return 2 if self.planar else 1

    @property
    def coefficient_functions(self) -> Coefficients:
        """The coefficient functions in use: ``coefficients``, or those of ``variant``."""
        return self.coefficients or coefficients_for(self.variant)

    @property
    def symbolic(self) -> bool:
        """True when the equations come from the sympy derivation (paper and lamb, no
        ``coefficients`` object), False for the numeric path."""
        return self.coefficients is None and self.variant in SYMBOLIC_VARIANTS


@dataclass
class ReferenceSolution:
    """Samples of a reference run.

    ``p``, ``v``: sphere centres and velocities, shape ``(n, 2, dim)``. ``s``, ``s_dot``: the
    internal-mass displacements and rates, shape ``(n, 2)`` (commanded ones evaluated from their
    input). ``contact_time``: the time the spheres touched (``d = R1 + R2``) if they did; the
    integration stops there and only the requested times before it are returned.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    contact_time: float | None


def finite(value: float, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def _validate_system(system: ReferenceSystem) -> None:
    if finite(system.rho, "ReferenceSystem.rho") <= 0.0:
        raise ValueError(f"ReferenceSystem.rho must be positive, got {system.rho!r}")
    if system.variant not in VARIANTS:
        raise ValueError(
            f"ReferenceSystem.variant must be one of {VARIANTS}, got {system.variant!r}"
        )
    if system.coefficients is not None and not isinstance(system.coefficients, Coefficients):
        raise TypeError(
            "ReferenceSystem.coefficients must provide name and at(rho, R_1, R_2, d) "
            f"(comparisons.reference.coefficients.Coefficients), got {system.coefficients!r}"
        )
    if not isinstance(system.planar, bool):
        raise TypeError(f"ReferenceSystem.planar must be a bool, got {system.planar!r}")
    if not isinstance(system.spheres, tuple) or len(system.spheres) != 2:
        raise TypeError("ReferenceSystem.spheres must be a tuple of exactly two Sphere")
    for i, sph in enumerate(system.spheres, start=1):
        where = f"spheres[{i - 1}] (sphere {i})"
        if not isinstance(sph, Sphere):
            raise TypeError(f"{where} must be a Sphere, got {type(sph).__name__}")
        if finite(sph.R, f"{where}.R") <= 0.0:
            raise ValueError(f"{where}.R must be positive, got {sph.R!r}")
        if finite(sph.m, f"{where}.m") < 0.0:
            raise ValueError(f"{where}.m (shell mass) must be non-negative, got {sph.m!r}")
        im = sph.mass
        if not isinstance(im, InternalMass):
            raise TypeError(f"{where}.mass must be an InternalMass, got {type(im).__name__}")
        if finite(im.mu, f"{where}.mass.mu") < 0.0:
            raise ValueError(f"{where}.mass.mu must be non-negative, got {im.mu!r}")
        if len(im.axis) != 2:
            raise ValueError(f"{where}.mass.axis must have two components, got {im.axis!r}")
        ax = (
            finite(im.axis[0], f"{where}.mass.axis[0]"),
            finite(im.axis[1], f"{where}.mass.axis[1]"),
        )
        if abs(math.hypot(*ax) - 1.0) > _UNIT_TOL:
            raise ValueError(f"{where}.mass.axis must be a unit vector, got {im.axis!r}")
        if not system.planar and ax != (1.0, 0.0):
            raise ValueError(
                f"{where}.mass.axis must be (1.0, 0.0) in a line system, got {im.axis!r}"
            )
        k = finite(im.k, f"{where}.mass.k")
        c = finite(im.c, f"{where}.mass.c")
        if im.input is not None:
            if not isinstance(im.input, Input):
                raise TypeError(
                    f"{where}.mass.input must provide value/rate/accel, got {im.input!r}"
                )
            if k != 0.0 or c != 0.0:
                raise ValueError(
                    f"{where}.mass.k and .c apply to compliant masses only (input is None); "
                    f"got k={im.k!r}, c={im.c!r} with a commanded input"
                )
        else:
            if k < 0.0:
                raise ValueError(f"{where}.mass.k (spring stiffness) must be >= 0, got {im.k!r}")
            if c < 0.0:
                raise ValueError(f"{where}.mass.c (damping) must be >= 0, got {im.c!r}")
            if im.mu <= 0.0:
                raise ValueError(
                    f"{where}.mass.mu must be positive for a compliant mass, got {im.mu!r}"
                )
