"""Write results/report.md and results/metrics.json from scenario results (each atomically:
a temporary file in the same folder, then ``os.replace``)."""

from __future__ import annotations

import json
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco

from comparisons.scenarios import ScenarioResult
from comparisons.scenarios.result import replace_atomically


def _write_text(path: Path, text: str) -> None:
    replace_atomically(path, lambda tmp: tmp.write_text(text))


def metric_value(m) -> str:  # noqa: ANN001 (a Metric)
    """A metric's value as reported: the number, or "nothing compared (n samples)"."""
    if m.nothing_compared:
        return f"nothing compared ({m.compared} sample(s) after t = 0)"
    return f"{m.value:.3g}"


def write_metrics(results: Sequence[ScenarioResult], path: Path) -> None:
    """metrics.json: per scenario its data (samples, parameters) and metrics with tolerances."""
    payload = {
        r.name: {
            **r.data,
            "metrics": {
                k: {"value": m.value, "tolerance": m.tolerance, "ok": m.ok}
                | ({} if m.compared is None else {"compared": m.compared})
                for k, m in r.metrics.items()
            },
        }
        for r in results
    }
    _write_text(path, json.dumps(payload, indent=1))


def write_report(
    results: Sequence[ScenarioResult],
    path: Path,
    elapsed: float,
    failed: Mapping[str, str] | None = None,
) -> None:
    """report.md: the figures and a table of agreement metrics against their tolerances, and the
    scenarios that `failed` to run (name: traceback), each with its error's last line."""
    lines = [
        "# Coupled spheres: MuJoCo against the full-Lagrangian reference",
        "",
        f"mujoco {mujoco.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}; main job {elapsed:.0f} s.",
        "",
        "Units are the paper's, consistent and SI (it quotes k in N/m): lengths in m, masses "
        "in kg, time in s, frequencies in rad/s, phases in rad (degrees where said).",
        "",
        "A metric is ok when its value is at most its tolerance. Most tolerances bound an "
        "accuracy; a tolerance of 0 or below (or 1 or 10 for a ratio of drifts) checks a sign "
        "or a size relation instead (attraction, repulsion, a drift of the same size with and "
        "without a constraint): such rows say which way the physics went, not how accurately.",
        "",
        "| scenario | metric | value | tolerance | ok |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in results:
        for m in r.metrics.values():
            lines.append(
                f"| {r.name} | {m.description} | {metric_value(m)} | {m.tolerance:.3g} | "
                f"{'yes' if m.ok else '**NO**'} |"
            )
    for name, text in (failed or {}).items():
        last = text.strip().splitlines()[-1] if text.strip() else "(no message)"
        lines.append(f"| {name} | failed to run: {last.replace('|', '/')} | - | - | **NO** |")
    for r in results:
        lines += ["", f"## {r.title}", ""]
        if r.figure is not None:
            lines.append(f"![{r.name}]({r.figure.name})")
        lines += [f"- {note}" for note in r.notes]
    _write_text(path, "\n".join(lines) + "\n")
