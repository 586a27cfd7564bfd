"""A chunk rolled out in segments (comparisons.sweeps.segments) is the same physics as one call.

Each segment of steps continues from the full physics state where the last one ended, so the
trajectories, and every number in the rows, are those of a single ``mujoco.rollout`` call over
the whole horizon; and the arrays a chunk keeps are bounded by the segment, not by T.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mujoco import rollout as mj_rollout

from comparisons import sweeps
from comparisons.sweeps import segments

NUMERICS = sweeps.Numerics(T=5.0)
MEASURED = ("drift_rate", "d_start", "d_end", "contact_time", "xi2_max")


def _points() -> list[dict[str, float]]:
    base = sweeps.LINE_HOLD_PARAMETERS
    # two models (k), and a pair that touches (contact_time set; MuJoCo's contact then acts)
    return [
        {**base, "omega": 3.0},
        {**base, "omega": 3.4, "k": 60.0},
        {**base, "omega": 3.2, "d0": 4.3, "amplitude": 1.5},
    ]


def _rows(
    monkeypatch, segment_bytes: int, threads: int, engine: str = "rollout"
) -> tuple[list[dict], list[tuple]]:
    """The chunk's rows with segments of at most `segment_bytes` of states, and the shapes of
    the states of each mujoco.rollout call made."""
    calls = []
    real = mj_rollout.rollout

    def counted(*args, **kwargs):
        calls.append(kwargs["state"].shape)
        return real(*args, **kwargs)

    monkeypatch.setattr(segments, "SEGMENT_BYTES", segment_bytes)
    monkeypatch.setattr(mj_rollout, "rollout", counted)
    sweeps.clear_models()
    rows = sweeps.run_chunk(_points(), NUMERICS, threads=threads, engine=engine)
    monkeypatch.undo()
    return rows, calls


@pytest.mark.parametrize("threads", [2, 1])
def test_segments_give_the_rows_of_one_call(monkeypatch, threads) -> None:
    # each call rolls one step into the next segment (the warnings check), and drops it
    one, calls = _rows(monkeypatch, 1 << 30, threads)
    assert [shape[:2] for shape in calls] == [(3, NUMERICS.nstep + 1)]
    split, calls = _rows(monkeypatch, 100_000, threads)
    assert len(calls) > 5 and sum(shape[1] - 1 for shape in calls) == NUMERICS.nstep
    assert all(8 * math.prod(shape) <= 100_000 for shape in calls)
    assert [r["status"] for r in one] == ["ok"] * 3
    assert not math.isnan(one[2]["contact_time"])  # the touching pair is in the test
    for a, b in zip(one, split, strict=True):
        for name in MEASURED:
            assert a[name] == b[name] or (math.isnan(a[name]) and math.isnan(b[name])), name


@pytest.mark.parametrize("segment_bytes", [1 << 30, 100_000])
def test_batch_engine_gives_the_rows_of_rollout(monkeypatch, segment_bytes) -> None:
    """mujoco.batch.Batch steps the same physics as mujoco.rollout, in one segment or many."""
    one, _ = _rows(monkeypatch, 1 << 30, 2)
    batch, calls = _rows(monkeypatch, segment_bytes, 2, "batch")
    assert not calls  # (mujoco.rollout was not called)
    assert [r["status"] for r in batch] == ["ok"] * 3
    for a, b in zip(one, batch, strict=True):
        for name in MEASURED:
            assert a[name] == b[name] or (math.isnan(a[name]) and math.isnan(b[name])), name


def test_chunk_memory_is_bounded_by_the_segment(monkeypatch) -> None:
    """The state and control arrays are one segment's, whatever T; only the trace (two numbers
    per step and run) grows with it."""
    monkeypatch.setattr(segments, "SEGMENT_BYTES", 1 << 17)
    sweeps.clear_models()
    long = sweeps.Numerics(T=60.0)
    rows = sweeps.run_chunk(_points()[:2], long, threads=2)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    sizes = {name: a.nbytes for name, a in segments._BUFFERS.items()}
    assert sizes["state"] <= 1 << 17 and sizes["ctrl"] <= 1 << 17
    assert sizes["trace"] == 2 * (long.nstep + 1) * 2 * 8
    sweeps.clear_models()
    assert not segments._BUFFERS


def test_buffer_is_a_contiguous_prefix() -> None:
    segments.clear_buffers()
    big = segments.buffer("x", (4, 10, 3))
    small = segments.buffer("x", (2, 7, 3))
    assert small.flags.c_contiguous and np.shares_memory(big, small)
    segments.clear_buffers()


def test_engine_on_the_command_line_and_refused_when_unknown(tmp_path) -> None:
    argv = ["--omega", "3.0,3.4", "--T", "5", "--no-progress"]
    for engine in ("rollout", "batch"):
        assert sweeps.main([*argv, "--engine", engine, "--out", str(tmp_path / engine)]) == 0
    rows = {e: sweeps.load_rows(tmp_path / e / "results.csv") for e in ("rollout", "batch")}
    assert [r["drift_rate"] for r in rows["rollout"]] == [r["drift_rate"] for r in rows["batch"]]
    with pytest.raises(ValueError, match="rollout, batch"):
        sweeps.run_sweep({"omega": [3.0]}, None, numerics=NUMERICS, engine="gpu", progress=False)
