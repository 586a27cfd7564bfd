"""Write results/report.md and results/metrics.json from scenario results."""

from __future__ import annotations

import json
import platform
from collections.abc import Sequence
from pathlib import Path

import mujoco

from comparisons.scenarios import ScenarioResult


def write_metrics(results: Sequence[ScenarioResult], path: Path) -> None:
    """metrics.json: per scenario its data (samples, parameters) and metrics with tolerances."""
    payload = {
        r.name: {
            **r.data,
            "metrics": {
                k: {"value": m.value, "tolerance": m.tolerance, "ok": m.ok}
                for k, m in r.metrics.items()
            },
        }
        for r in results
    }
    path.write_text(json.dumps(payload, indent=1))


def write_report(results: Sequence[ScenarioResult], path: Path, elapsed: float) -> None:
    """report.md: the figures and a table of agreement metrics against their tolerances."""
    lines = [
        "# Coupled spheres: MuJoCo against the full-Lagrangian reference",
        "",
        f"mujoco {mujoco.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}; main job {elapsed:.0f} s.",
        "",
        "| scenario | metric | value | tolerance | ok |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in results:
        for m in r.metrics.values():
            lines.append(
                f"| {r.name} | {m.description} | {m.value:.3g} | {m.tolerance:.3g} | "
                f"{'yes' if m.ok else '**NO**'} |"
            )
    for r in results:
        lines += ["", f"## {r.title}", ""]
        if r.figure is not None:
            lines.append(f"![{r.name}]({r.figure.name})")
        lines += [f"- {note}" for note in r.notes]
    path.write_text("\n".join(lines) + "\n")
