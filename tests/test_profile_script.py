"""scripts/profile_compute.py instruments the plugin's compute from its source: every anchor it
reads the cycle counter at is still in compute.py, once each, in order (a refactor of compute
must update the profile, not leave it silently timing the wrong parts)."""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import profile_compute  # noqa: E402

from hydro_plugin.engine import compute  # noqa: E402


def test_every_anchor_is_in_compute_in_order() -> None:
    source = inspect.getsource(compute._evaluate)
    positions = [source.find(anchor) for anchor, _, _ in profile_compute.ANCHORS]
    assert all(p >= 0 for p in positions)
    assert positions == sorted(positions)
    instrumented = profile_compute.instrumented_source()
    assert instrumented.count("_tick(ticks, ") == len(profile_compute.ANCHORS) + 1  # + its def
    compile(instrumented, "profiled_compute.py", "exec")
