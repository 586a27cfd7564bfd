"""Period means of the commanded rates, and the sinusoidal pieces of an input.

``[f g]`` is the mean of ``f g`` over an input period. Mean products ``[xi_i' xi_j']`` are
analytic for :class:`~comparisons.inputs.Sinusoid` and :class:`~comparisons.inputs.Hold` (equal
frequencies: ``A_i A_j w^2 / 2 cos(phi_i - phi_j)``; different frequencies: the slow
difference-frequency beat is kept and the sum frequency dropped);
:class:`~comparisons.inputs.Switched` inputs are averaged piece by piece (the pieces active at
``t``); any other input is averaged numerically over the centred window ``window`` (its period,
in seconds).
"""

from __future__ import annotations

import cmath
import math

import numpy as np

from comparisons.inputs import Hold, Input, Sinusoid, Switched

_WINDOW_POINTS = 64  # midpoint-rule samples per numerical averaging window


def _leaf(inp: Input, t: float) -> Input:
    """The non-switched piece of ``inp`` active at ``t``."""
    while isinstance(inp, Switched):
        inp = inp.first if t < inp.t_switch else inp.second
    return inp


def _positive(s: Sinusoid) -> tuple[float, float, float]:
    """``(A, w, phi)`` with ``w >= 0`` such that ``s - offset = A cos(w t + phi)``."""
    if s.omega < 0.0:
        return s.amplitude, -s.omega, -s.phase
    return s.amplitude, s.omega, s.phase


def mean_rate_product(a: Input, b: Input, t: float, window: float | None = None) -> float:
    """The period average ``[a' b']`` of two input rates around ``t`` (length^2 / s^2).

    Sinusoid/Hold pieces: ``A_a A_b w_a w_b / 2 cos((w_a - w_b) t + phi_a - phi_b)`` (the
    sum-frequency part averages out; for equal frequencies this is the constant
    ``A_a A_b w^2 / 2 cos(phi_a - phi_b)``). Switched inputs use the pieces active at ``t``. Any
    other piece is averaged with the midpoint rule over ``[t - window/2, t + window/2]``.
    """
    la, lb = _leaf(a, t), _leaf(b, t)
    if isinstance(la, Hold) or isinstance(lb, Hold):
        return 0.0
    if isinstance(la, Sinusoid) and isinstance(lb, Sinusoid):
        A1, w1, p1 = _positive(la)
        A2, w2, p2 = _positive(lb)
        return 0.5 * A1 * A2 * w1 * w2 * math.cos((w1 - w2) * t + p1 - p2)
    if window is None or not window > 0.0:
        raise ValueError(
            f"cannot average {type(la).__name__} analytically; pass window= (its period, s)"
        )
    h = window / _WINDOW_POINTS
    ts = t - 0.5 * window + h * (np.arange(_WINDOW_POINTS) + 0.5)
    return float(np.mean([la.rate(float(s)) * lb.rate(float(s)) for s in ts]))


def harmonic(inp: Input, t: float, joint: str) -> tuple[complex, float, float]:
    """``(X, w, mean)`` with ``w >= 0`` and ``xi = mean + Re(X e^{i w t})`` for the active piece."""
    leaf = _leaf(inp, t)
    if isinstance(leaf, Hold):
        return 0j, 0.0, float(leaf.position)
    if isinstance(leaf, Sinusoid):
        A, w, phi = _positive(leaf)
        if w == 0.0:
            return 0j, 0.0, float(leaf.value(t))
        return A * cmath.exp(1j * phi), w, float(leaf.offset)
    raise ValueError(
        f"input '{joint}' drives a compliant neighbour: the averaged model needs Sinusoid, Hold "
        f"or Switched sinusoidal pieces there, got {type(leaf).__name__}"
    )


def switches(inp: Input) -> list[float]:
    if isinstance(inp, Switched):
        return [float(inp.t_switch), *switches(inp.first), *switches(inp.second)]
    return []


def frequencies(inp: Input) -> list[float]:
    if isinstance(inp, Switched):
        return frequencies(inp.first) + frequencies(inp.second)
    if isinstance(inp, Sinusoid):
        return [abs(inp.omega)]
    return []
