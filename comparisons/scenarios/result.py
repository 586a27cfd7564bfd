"""What a scenario returns: its metrics with their tolerances, figure, data and notes."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparisons.inputs import Input
from hydro_plugin.atomic_files import replace_atomically
from mjcf import builder

#: A comparison over fewer samples than this (after the common initial state) compared nothing.
MIN_COMPARED = 2


@dataclass
class Metric:
    """A measured number and the bound it must meet (value <= tolerance).

    ``compared``: for a comparison of two runs, how many samples it compared after t = 0 (where
    both start from the same state by construction, so a sample there cannot differ); fewer than
    :data:`MIN_COMPARED` fails as "nothing compared", whatever the value. None: not a sampled
    comparison.
    """

    value: float
    tolerance: float
    description: str
    compared: int | None = None

    @property
    def nothing_compared(self) -> bool:
        return self.compared is not None and self.compared < MIN_COMPARED

    @property
    def ok(self) -> bool:
        return bool(
            not self.nothing_compared and np.isfinite(self.value) and self.value <= self.tolerance
        )


@dataclass
class ScenarioResult:
    name: str
    title: str
    metrics: dict[str, Metric]
    figure: Path | None
    data: dict[str, object]
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(m.ok for m in self.metrics.values())


Progress = Callable[[float], None] | None


def config_parameters(
    config: builder.SystemConfig, inputs: Mapping[str, Input]
) -> dict[str, object]:
    """The parameters of `config` and its `inputs`, as written to metrics.json."""
    return {
        "rho": config.rho,
        "variant": config.variant,
        "timestep": config.timestep,
        "integrator": config.integrator,
        "spheres": [
            {
                "R": s.R,
                "m": s.m,
                "mu": s.mass.mu,
                "position": list(s.position),
                "mass_axis": s.mass.axis,
                "commanded": s.mass.commanded,
                "k": s.mass.k,
                "damping": s.mass.damping,
            }
            for s in config.spheres
        ],
        "inputs": {name: repr(inp) for name, inp in inputs.items()},
    }


def save_figure(fig, path: Path) -> Path:
    """Write `fig` to `path` as PNG, atomically (and close it)."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        replace_atomically(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    finally:
        plt.close(fig)
    return path
