"""The paper's input commands, by figure."""

from __future__ import annotations

import math

from comparisons.inputs import Input, Sinusoid


def fig2_inputs() -> dict[str, Input]:
    """Fig. 2 (Sec. II.B): xi1 = cos t, xi2 = cos(t - 11 pi / 12)."""
    return {"xi1": Sinusoid(1.0, 1.0, 0.0), "xi2": Sinusoid(1.0, 1.0, -11.0 * math.pi / 12.0)}


def fig10_inputs() -> dict[str, Input]:
    """Fig. 10 (Sec. III.B): xi1 = cos 4t, xi2 = -cos 4t, both along the inertial x axis."""
    return {"xi1": Sinusoid(1.0, 4.0, 0.0), "xi2": Sinusoid(-1.0, 4.0, 0.0)}
