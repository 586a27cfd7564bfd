"""Prescribed inputs for the commanded internal masses.

An input is a smooth function of time with its first two derivatives. Both the MuJoCo rollouts
(which drive a position servo with it) and the independent reference (which prescribes it
exactly) read the same object, so the two are compared on identical commands.

Units: time in seconds, displacement in model length units (the paper's, unitless), angles in
radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Input(Protocol):
    """A commanded internal-mass displacement xi(t) measured from the sphere centre."""

    def value(self, t: float) -> float:
        """xi(t)."""
        ...

    def rate(self, t: float) -> float:
        """d xi / dt."""
        ...

    def accel(self, t: float) -> float:
        """d^2 xi / dt^2."""
        ...


@dataclass(frozen=True)
class Sinusoid:
    """xi(t) = offset + amplitude * cos(omega * t + phase)."""

    amplitude: float = 1.0
    omega: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "offset"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Sinusoid.{name} must be finite, got {getattr(self, name)!r}")

    def value(self, t: float) -> float:
        return self.offset + self.amplitude * math.cos(self.omega * t + self.phase)

    def rate(self, t: float) -> float:
        return -self.amplitude * self.omega * math.sin(self.omega * t + self.phase)

    def accel(self, t: float) -> float:
        return -self.amplitude * self.omega**2 * math.cos(self.omega * t + self.phase)


@dataclass(frozen=True)
class Hold:
    """xi(t) = value, constant (the 'no input' case)."""

    position: float = 0.0

    def value(self, t: float) -> float:
        return self.position

    def rate(self, t: float) -> float:
        return 0.0

    def accel(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True)
class Switched:
    """`first` before `t_switch`, `second` from then on.

    The switch is a jump in the input's velocity and acceleration, so it is only as smooth as the
    two pieces agree at `t_switch`; choose `second.phase` to keep the position continuous
    (see :func:`continuous_switch`).
    """

    first: Input
    second: Input
    t_switch: float

    def _active(self, t: float) -> Input:
        return self.first if t < self.t_switch else self.second

    def value(self, t: float) -> float:
        return self._active(t).value(t)

    def rate(self, t: float) -> float:
        return self._active(t).rate(t)

    def accel(self, t: float) -> float:
        return self._active(t).accel(t)


def continuous_switch(first: Sinusoid, omega2: float, t_switch: float) -> Switched:
    """Switch `first` to frequency `omega2` at `t_switch` keeping position and velocity continuous.

    The second sinusoid's amplitude and phase are chosen so that xi and xi' match at the switch
    (its amplitude is then sqrt(xi^2 + (xi'/omega2)^2)).
    """
    xi = first.value(t_switch) - first.offset
    xi_dot = first.rate(t_switch)
    amplitude = math.hypot(xi, xi_dot / omega2)
    # amplitude*cos(omega2*t_s + phase) = xi and -amplitude*omega2*sin(...) = xi_dot
    angle = math.atan2(-xi_dot / omega2, xi)
    phase = angle - omega2 * t_switch
    second = Sinusoid(amplitude=amplitude, omega=omega2, phase=phase, offset=first.offset)
    return Switched(first=first, second=second, t_switch=t_switch)


def sample(inp: Input, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, rate and acceleration of `inp` at the times `t`."""
    t = np.asarray(t, dtype=float)
    value = np.array([inp.value(float(s)) for s in t.ravel()]).reshape(t.shape)
    rate = np.array([inp.rate(float(s)) for s in t.ravel()]).reshape(t.shape)
    accel = np.array([inp.accel(float(s)) for s in t.ravel()]).reshape(t.shape)
    return value, rate, accel
