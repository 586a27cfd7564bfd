"""Shared systems and helpers of the reference tests (tests/test_reference_*.py).

Each test states one property of the paper's model (Dear, Kelly, Choset, "Control and
Locomotion of Hydrodynamically Coupled Rigid Spheres"): the Lagrangian of Eq. 3 (line) or
Eq. 12 (plane) plus the internal masses of Eq. 5 / Eq. 15 and the spring of Eq. 7.

Here: the paper's Fig. 2, Fig. 10 and Sec. II.C systems, separation and period means, and the
mirror images of a system.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from comparisons.inputs import Hold, Sinusoid
from comparisons.reference import (
    InternalMass,
    ReferenceSolution,
    ReferenceSystem,
    Sphere,
)

PHASE_FIG2 = -11.0 * math.pi / 12.0


def added_mass(rho: float, R: float) -> float:
    """Isolated added mass of a sphere, (2/3) pi rho R^3 (the far-field limit of M_i - m_i)."""
    return 2.0 / 3.0 * math.pi * rho * R**3


def commanded(mu: float, inp, axis=(1.0, 0.0)) -> InternalMass:
    return InternalMass(mu=mu, axis=axis, input=inp)


def fig2_system(planar: bool = False, variant: str = "paper") -> ReferenceSystem:
    """Sec. II.B / Fig. 2: rho = 1, R = 2, m = 0, mu = 5, xi1 = cos t, xi2 = cos(t - 11 pi/12)."""
    s1 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid()))
    s2 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(phase=PHASE_FIG2)))
    return ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=planar, variant=variant)


def fig10_system(variant: str = "paper") -> ReferenceSystem:
    """Sec. III.B / Fig. 10: Fig. 2 parameters, xi1 = cos 4t, xi2 = -cos 4t along inertial x."""
    s1 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(omega=4.0)))
    s2 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(amplitude=-1.0, omega=4.0)))
    return ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=True, variant=variant)


FIG10_P0 = ((-4.0, -4.0), (4.0, 4.0))


def compliant_system(c: float = 0.0) -> ReferenceSystem:
    """Sec. II.C: xi1 held at 0, xi2 a compliant mass (mu2 = 5, k = 45, damping c)."""
    s1 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Hold(0.0)))
    s2 = Sphere(R=2.0, m=0.0, mass=InternalMass(mu=5.0, k=45.0, c=c))
    return ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=False)


def compliant_period(system: ReferenceSystem) -> float:
    """Far-field period of the compliant mass against its free sphere (reduced mass mu M/(mu+M))."""
    sph = system.spheres[1]
    big = sph.m + added_mass(system.rho, sph.R)
    reduced = sph.mass.mu * big / (sph.mass.mu + big)
    return 2.0 * math.pi / math.sqrt(sph.mass.k / reduced)


def separation(sol: ReferenceSolution) -> np.ndarray:
    return np.linalg.norm(sol.p[:, 1, :] - sol.p[:, 0, :], axis=-1)


def period_mean(sol: ReferenceSolution, values: np.ndarray, t_centre: float, period: float):
    window = (sol.t >= t_centre - period / 2) & (sol.t < t_centre + period / 2)
    return float(np.mean(values[window]))


def negated(system: ReferenceSystem) -> ReferenceSystem:
    """x -> -x for the (x-axis, sinusoidal) inputs: every commanded displacement changes sign."""

    def flip(sph: Sphere) -> Sphere:
        inp = sph.mass.input
        neg = Sinusoid(
            amplitude=-inp.amplitude, omega=inp.omega, phase=inp.phase, offset=-inp.offset
        )
        return replace(sph, mass=replace(sph.mass, input=neg))

    return replace(system, spheres=tuple(flip(sph) for sph in system.spheres))


def mirrored(system: ReferenceSystem) -> ReferenceSystem:
    """x -> -x and relabel 1 <-> 2: spheres swap and every input (along x) changes sign."""
    neg = negated(system)
    return replace(neg, spheres=(neg.spheres[1], neg.spheres[0]))
