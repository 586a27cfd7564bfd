"""Frequency responses of transfer functions: magnitude and unwrapped phase, quarter-period
crossings."""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, signal


def as_tf(tf) -> signal.TransferFunction:
    if isinstance(tf, signal.TransferFunction):
        return tf
    if isinstance(tf, signal.lti):
        return tf.to_tf()
    raise TypeError(f"expected a scipy.signal lti / TransferFunction, got {type(tf).__name__}")


def phase_of(h: np.ndarray) -> np.ndarray:
    """Unwrapped phase (rad) of a frequency response sampled in increasing frequency.

    A response that is exactly real and negative has phase +pi (not -pi); the first sample is in
    (-pi, pi] (within 1e-9 of -pi counts as +pi); continuity decides the rest.
    """
    h = np.asarray(h, dtype=complex)
    h = h.real + 1j * (h.imag + 0.0)  # -0.0 + 0.0 = +0.0: real negative values get +pi
    phase = np.unwrap(np.angle(h))
    if phase.size and phase[0] <= -math.pi + 1e-9:
        phase = phase + 2.0 * math.pi
    return phase


def bode(tf, w) -> tuple[np.ndarray, np.ndarray]:
    """``(|H(jw)|, arg H(jw))`` at the frequencies `w` (rad/s): absolute magnitude (not dB) and
    unwrapped phase in rad (:func:`phase_of`)."""
    tf = as_tf(tf)
    s = 1j * np.asarray(w, dtype=float)
    h = np.polyval(tf.num, s) / np.polyval(tf.den, s)
    return np.abs(h), phase_of(h)


def quarter_period_crossings(
    tf, w_min: float = 1e-3, w_max: float = 1e3, n: int = 20001
) -> np.ndarray:
    """Frequencies (rad/s) in ``[w_min, w_max]`` where ``|arg H(jw)|`` crosses ``pi / 2``.

    Numerically: sign changes of ``Re(num(jw) conj(den(jw)))`` (the sign of ``cos arg H``,
    continuous through the undamped zero and pole where the phase jumps by pi) on a log grid of
    `n` points, refined with Brent's method. Tangencies are not reported.
    """
    tf = as_tf(tf)

    def f(w: float) -> float:
        s = 1j * w
        return float((np.polyval(tf.num, s) * np.conj(np.polyval(tf.den, s))).real)

    grid = np.geomspace(w_min, w_max, n)
    values = np.array([f(w) for w in grid])
    out = []
    for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        out.append(optimize.brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-14))
    out.extend(grid[values == 0.0])
    return np.sort(np.array(out, dtype=float))
