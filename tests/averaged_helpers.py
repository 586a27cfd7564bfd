"""Shared helpers of the averaged-model tests (tests/test_averaged_*.py).

The paper (Dear, Kelly, Choset) approximates the coupled spheres by a fast kinematic oscillation
(Eq. 6, or the Sec. II.C transfer function for a passive sphere) plus a slow drift driven by the
period-averaged force (Eq. 4 on the line, Eq. 10 across it, Eqs. 13-14 in the plane). Each test
states one claim and checks it against the independent full-Lagrangian reference
(comparisons/reference.py). Measured numbers are quoted next to each bound.

Here: reference runs, the separation and angle of the line of centres, period means, and shared
configurations and inputs.
"""

from __future__ import annotations

import math

import numpy as np

from comparisons.averaged import AveragedSolution
from comparisons.inputs import Sinusoid
from comparisons.reference import ReferenceSolution, integrate
from comparisons.systems import reference_positions, reference_system
from mjcf import builder

TWO_PI = 2.0 * math.pi


def run_reference(config, inputs, t) -> ReferenceSolution:
    return integrate(reference_system(config, inputs), t, p0=reference_positions(config))


def separation(p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p[:, 1, :] - p[:, 0, :], axis=-1)


def angle(p: np.ndarray) -> np.ndarray:
    r = p[:, 1, :] - p[:, 0, :]
    return np.unwrap(np.arctan2(r[:, 1], r[:, 0]))


def period_mean(t: np.ndarray, values: np.ndarray, t_centre: float, period: float) -> float:
    window = (t >= t_centre - period / 2) & (t < t_centre + period / 2)
    return float(np.mean(values[window]))


def separation_error(av: AveragedSolution, ref: ReferenceSolution) -> tuple[np.ndarray, ...]:
    """``(t, |d_hat - d_ref|, d_ref)`` on the samples both runs have (before either contact)."""
    n = min(av.t.size, ref.t.size)
    d_ref = separation(ref.p[:n])
    return av.t[:n], np.abs(av.separation[:n] - d_ref), d_ref


def fig5_config(damping: float = 0.0) -> builder.SystemConfig:
    return builder.line_compliant(mu=(20.0, 5.0), damping=damping)


class Wrapped:
    """A sinusoid hidden behind a generic input, so it is averaged numerically."""

    def __init__(self, inner: Sinusoid) -> None:
        self.inner = inner

    def value(self, t):
        return self.inner.value(t)

    def rate(self, t):
        return self.inner.rate(t)

    def accel(self, t):
        return self.inner.accel(t)
