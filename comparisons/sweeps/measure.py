"""The measured quantity: the drift rate of the separation, and what the rows keep beside it.

The separation ``d(t) = x2 - x1`` oscillates at the input frequency about a slowly moving mean.
It is averaged over exactly one input period (a running boxcar of ``round(2 pi / (omega h))``
steps, so the input's harmonics cancel), and the *drift rate* is the least-squares slope of that
period mean against time over the whole run (over the part before contact, if the spheres touch):
negative = attraction, positive = repulsion, in length units per second. The rows also keep the
first and last period means (``d_start``, ``d_end``), the contact time (``R1 + R2`` reached;
empty if never) and the largest ``|xi2|`` (the compliant mass's joint range is +-1.7: a value
there means it hit its stop). ``band_lo``/``band_hi`` are the paper's analytic attraction band
(:func:`comparisons.transfer.attraction_band`, linear response at ``d0`` with the point's
damping; empty when there is none).
"""

from __future__ import annotations

import math

import numpy as np

from comparisons import transfer
from mjcf import builder

MEASURED = ("drift_rate", "d_start", "d_end", "contact_time", "xi2_max", "band_lo", "band_hi")


def drift_rate(d: np.ndarray, h: float, omega: float) -> float:
    """Least-squares slope of the one-period running mean of `d` (sampled every `h` from t = 0).

    NaN when the run is shorter than two input periods. A negative `omega` is the same period.
    """
    window = max(1, int(round(2.0 * math.pi / (abs(omega) * h))))
    if d.size < 2 * window:
        return math.nan
    csum = np.concatenate(([0.0], np.cumsum(d)))
    mean = (csum[window:] - csum[:-window]) / window
    t = h * (np.arange(mean.size) + 0.5 * (window - 1))
    t = t - t.mean()
    # elementwise sums, not np.dot: a BLAS call here costs milliseconds on a busy machine
    return float((t * (mean - mean.mean())).sum() / (t * t).sum())


def measure(
    d: np.ndarray, xi2: np.ndarray, h: float, omega: float, contact_distance: float
) -> dict[str, float]:
    """A row's measurements of one run: separation `d` and ``xi2`` sampled every `h` from 0."""
    touching = np.flatnonzero(d <= contact_distance)
    contact_time = math.nan
    if touching.size:
        contact_time = float(touching[0] * h)
        d, xi2 = d[: touching[0]], xi2[: touching[0]]
    window = max(1, int(round(2.0 * math.pi / (abs(omega) * h))))
    finite = bool(np.all(np.isfinite(d)))
    return {
        "drift_rate": drift_rate(d, h, omega) if finite else math.nan,
        "d_start": float(d[:window].mean()) if d.size >= window and finite else math.nan,
        "d_end": float(d[-window:].mean()) if d.size >= window and finite else math.nan,
        "contact_time": contact_time,
        "xi2_max": float(np.abs(xi2).max()) if xi2.size else math.nan,
    }


def band(config: builder.SystemConfig, damping: float) -> tuple[float, float]:
    """The analytic attraction band of `config` with `damping` (NaN, NaN when there is none)."""
    edges = transfer.attraction_band(config, damping)
    return (math.nan, math.nan) if edges is None else (float(edges[0]), float(edges[1]))
