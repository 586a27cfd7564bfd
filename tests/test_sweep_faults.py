"""Sweeps lose nothing and say when a point is not physics: invalid points refused and flagged
before running, MuJoCo resets and fluid plugin failures flagged (threaded and in the calling
thread) while the other points of the chunk are kept, negative grid values on the command line,
the output directory's lock, kill -9 and a truncated CSV."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from comparisons import sweeps
from comparisons.sweeps import chunk as chunk_module
from comparisons.sweeps import cli, faults, store
from comparisons.sweeps.grid import invalid_reason

NUMERICS = sweeps.Numerics(T=5.0)
ROOT = Path(__file__).resolve().parents[1]


def _point(**changes: float) -> dict[str, float]:
    return {**sweeps.LINE_HOLD_PARAMETERS, **changes}


@pytest.mark.parametrize(
    ("changes", "numerics", "words"),
    [
        ({"k": -1.0}, NUMERICS, "k = -1"),
        ({"damping": -0.1}, NUMERICS, "damping = -0.1"),
        ({"mu1": 0.0}, NUMERICS, "mu1 = 0"),
        ({"mu2": -5.0}, NUMERICS, "mu2 = -5"),
        ({"d0": 4.0}, NUMERICS, "d0 = 4 <= R1 + R2"),
        ({"d0": -8.0}, NUMERICS, "d0 = -8"),
        ({"omega": 0.0}, NUMERICS, "omega = 0"),
        ({"omega": math.nan}, NUMERICS, "omega = nan"),
        ({"k": math.inf}, NUMERICS, "k = inf"),
        ({"amplitude": -math.inf}, NUMERICS, "amplitude = -inf"),
        ({"omega": 1e306}, NUMERICS, "fewer than two timesteps"),
        ({"amplitude": 3.0}, NUMERICS, "beyond xi1's joint range"),
        ({"amplitude": 1000.0}, NUMERICS, "beyond xi1's joint range"),
        ({}, sweeps.Numerics(T=3.0), "shorter than two input periods"),
    ],
)
def test_invalid_points_have_a_reason(changes, numerics, words) -> None:
    reason = invalid_reason(_point(**changes), numerics)
    assert reason is not None and words in reason


@pytest.mark.parametrize(
    "changes", [{}, {"omega": -3.2}, {"amplitude": -1.7}, {"amplitude": 1.7}, {"k": 0.0}]
)
def test_valid_points_have_none(changes) -> None:
    assert invalid_reason(_point(**changes), NUMERICS) is None


def test_sweep_refuses_bad_points_and_computes_the_rest(tmp_path, capsys) -> None:
    """Bad points get rows with status invalid and their reason (no drift rate), before any
    rollout; the good point is computed as it would be alone; exit status 1, one line."""
    out = tmp_path / "bad"
    argv = ["--k", "-1,45", "--amplitude", "1,3", "--T", "5", "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "3 point(s) flagged" in err[0] and "3 invalid" in err[0]
    rows = sweeps.load_rows(out / "results.csv")
    assert len(rows) == 4
    by = {(r["k"], r["amplitude"]): r for r in rows}
    good = by[(45.0, 1.0)]
    assert good["status"] == "ok" and good["reason"] == ""
    alone = sweeps.run_chunk([_point()], NUMERICS, threads=1)[0]
    assert good["drift_rate"] == alone["drift_rate"]
    for k, a in ((-1.0, 1.0), (-1.0, 3.0), (45.0, 3.0)):
        row = by[(k, a)]
        assert row["status"] == "invalid" and row["reason"], row
        assert all(math.isnan(row[n]) for n in ("drift_rate", "d_start", "contact_time"))
    assert "k = -1" in by[(-1.0, 3.0)]["reason"]
    assert "joint range" in by[(45.0, 3.0)]["reason"]
    assert (out / "heatmap.png").exists()  # drawn with the flagged cells blank
    # flagged points are results: a rerun computes nothing and says the same
    assert cli.main(argv) == 1
    assert "0 computed" in capsys.readouterr().out


def test_nan_grid_value_is_one_point_and_resumes(tmp_path) -> None:
    """NaN != NaN: a NaN point is still found in the CSV and in sweep.json on a rerun."""
    out = tmp_path / "nan"
    grid = {"omega": [math.nan, 0.0]}
    first = sweeps.run_sweep(grid, out, numerics=NUMERICS, progress=False)
    assert first.computed == 2 and [r["status"] for r in first.rows] == ["invalid"] * 2
    again = sweeps.run_sweep(grid, out, numerics=NUMERICS, progress=False)
    assert again.computed == 0 and again.skipped == 2
    assert len(sweeps.load_rows(out / "results.csv")) == 2


@pytest.mark.parametrize("engine", ["rollout", "batch"])
def test_mujoco_reset_is_flagged_not_a_row(tmp_path, engine) -> None:
    """mu2 = 1e-9 and k = 1e9: MuJoCo warns (bad qacc) and resets the data within a few steps;
    mujoco.rollout then repeats that state. Today such rows looked normal (xi2_max 118.75, a
    drift rate): they are failed, naming the warning, and the good point beside them is kept."""
    points = [_point(mu2=1e-9), _point(), _point(k=1e9)]
    for threads in (2, 1):
        rows = sweeps.run_chunk(points, NUMERICS, threads=threads, engine=engine)
        assert [r["status"] for r in rows] == ["failed", "ok", "failed"], threads
        for row in (rows[0], rows[2]):
            assert "reset the data" in row["reason"] and "BADQACC" in row["reason"]
            assert math.isnan(row["drift_rate"]) and math.isnan(row["xi2_max"])
        alone = sweeps.run_chunk([points[1]], NUMERICS, threads=1)[0]
        assert rows[1]["drift_rate"] == alone["drift_rate"]


def test_trajectory_fault_finds_resets_freezes_and_nan() -> None:
    h, n = 1e-3, 50
    good = np.zeros((n, 3))
    good[:, 0] = h * np.arange(1, n + 1)
    good[:, 1] = np.linspace(0, 1, n)
    assert faults.trajectory_fault(good, 0.0, h) is None
    assert faults.trajectory_fault(good + [[10.0, 0, 0]], 10.0, h) is None
    reset = good.copy()
    reset[20:, 0] = 0.0  # mj_resetData: time 0 (and qpos0), repeated by rollout
    assert "reset" in faults.trajectory_fault(reset, 0.0, h)
    frozen = good.copy()
    frozen[30:] = frozen[29]  # rollout stopped stepping after a warning
    assert "step 31" in faults.trajectory_fault(frozen, 0.0, h)
    nan = good.copy()
    nan[40:, 1] = np.nan  # the plugin's failure in a rollout thread
    assert "non-finite at step 41" in faults.trajectory_fault(nan, 0.0, h)
    # the same rows as a later segment of a run, after 1000 steps: the run's step is named
    later = nan + [[1.0, 0, 0]]
    assert "non-finite at step 1041 (t = 1.041)" in faults.trajectory_fault(later, 1.0, h, 1000)
    skipped = good.copy()
    skipped[10:, 0] += h  # a step that is not h
    assert "instead of h" in faults.trajectory_fault(skipped, 0.0, h)


def test_chunk_fault_screen_misses_no_fault() -> None:
    """The chunk-wide screen (faults.faulty, one pass over a rollout's states) flags exactly the
    trajectories trajectory_fault names: resets, freezes, NaN and a wrong step among clean
    runs (one starting at t0 = 10), which pass."""
    h, n = 1e-3, 50
    good = np.zeros((n, 3))
    good[:, 0] = h * np.arange(1, n + 1)
    good[:, 1] = np.linspace(0, 1, n)
    later = good + [[10.0, 0, 0]]
    reset, frozen, nan, skipped = good.copy(), good.copy(), good.copy(), good.copy()
    reset[20:, 0] = 0.0
    frozen[30:] = frozen[29]
    nan[40:, 1] = np.nan
    skipped[10:, 0] += h
    states = np.array([good, reset, later, frozen, nan, skipped, good])
    t0 = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0]
    named = [faults.trajectory_fault(s, t, h) is not None for s, t in zip(states, t0, strict=True)]
    assert named == [False, True, False, True, True, True, False]
    assert list(faults.faulty(states, t0, h)) == named


def _tamper(monkeypatch, omega: float, step: int, value: float = math.nan, through=True) -> None:
    """The point at `omega` gets the control `value` at step index `step`, and at every later
    one with `through` (a NaN: the fluid plugin fails there, since it checks controls before
    MuJoCo does, in whichever thread runs that trajectory)."""
    real = chunk_module._prepare

    def prepare(point, numerics):
        run = real(point, numerics)
        if point["omega"] == omega:
            control = run.control

            def tampered(a, b, out):
                control(a, b, out)
                if a <= step < b or (through and step < a):
                    out[max(0, step - a) : None if through else step - a + 1, :] = value

            run.control = tampered
        return run

    monkeypatch.setattr(chunk_module, "_prepare", prepare)


@pytest.mark.parametrize(("threads", "engine"), [(2, "rollout"), (1, "rollout"), (2, "batch")])
@pytest.mark.parametrize("step", [200, 3200])
def test_plugin_failure_loses_only_its_point(monkeypatch, threads, engine, step) -> None:
    """A NaN control from `step` on: the plugin fails there. threads = 2: in a rollout worker (a
    warning, that trajectory NaN); threads = 1: the whole rollout call raises FatalError;
    engine batch: mujoco.batch.Batch raises SimulationError for that simulation. At step 3200
    the chunk runs in segments of ~500 steps, so the failure is in the seventh. Either way the
    chunk's other points are kept, equal to a clean run (through the later segments too), and
    the failing one is flagged with the plugin's message."""
    from comparisons.sweeps import segments

    if step > 1000:
        monkeypatch.setattr(segments, "SEGMENT_BYTES", 3 * 9 * 8 * 500)
    points = [_point(omega=w) for w in (3.0, 3.3, 3.6)]
    clean = sweeps.run_chunk(points, NUMERICS, threads=2)
    _tamper(monkeypatch, 3.3, step)
    rows = sweeps.run_chunk(points, NUMERICS, threads=threads, engine=engine)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "fluid plugin" in rows[1]["reason"] and "servo_xi1" in rows[1]["reason"]
    assert math.isnan(rows[1]["drift_rate"])
    for i in (0, 2):
        assert rows[i]["drift_rate"] == clean[i]["drift_rate"]


@pytest.mark.parametrize("engine", ["rollout", "batch"])
@pytest.mark.parametrize("threads", [2, 1])
def test_a_warning_at_a_segments_last_step_is_not_lost(monkeypatch, threads, engine) -> None:
    """Segments of 500 steps, a control MuJoCo warns about (BADCTRL: it zeroes the controls of
    that step, no reset) at the 500th step, the last of a segment, then at the horizon's last
    step: flagged, naming the warning, though the next call clears MuJoCo's counters. The
    same control one step past the horizon, or a NaN there, changes nothing."""
    from comparisons.sweeps import segments

    monkeypatch.setattr(segments, "SEGMENT_BYTES", 2 * 9 * 8 * 500)
    points = [_point(omega=w) for w in (3.0, 3.3)]
    clean = sweeps.run_chunk(points, NUMERICS, threads=2)
    for step, value, status in ((499, 1e11, "failed"), (4999, 1e11, "failed"),
                                (5000, 1e11, "ok"), (5000, math.nan, "ok")):  # fmt: skip
        with monkeypatch.context() as patch:
            _tamper(patch, 3.3, step, value, through=False)
            rows = sweeps.run_chunk(points, NUMERICS, threads=threads, engine=engine)
        assert [r["status"] for r in rows] == ["ok", status], (step, value, rows[1]["reason"])
        assert rows[0]["drift_rate"] == clean[0]["drift_rate"]
        if status == "failed":  # the step that warned, or (rollout) the one it did not take
            assert "BADCTRL" in rows[1]["reason"]
            assert re.search(rf"step ({step + 1}|{step + 2})\b", rows[1]["reason"])
        else:
            assert rows[1]["drift_rate"] == clean[1]["drift_rate"]


def test_negative_grid_values_on_the_command_line(tmp_path) -> None:
    """argparse took "-3.2,3.2", "-1e0" or "-4:-2:3" for options ("expected one argument")."""
    numeric = {"--omega", "--amplitude"}
    assert cli._join_negative(["--omega", "-4:-2:3", "--amplitude", "-1e0"], numeric) == [
        "--omega=-4:-2:3",
        "--amplitude=-1e0",
    ]
    assert cli._join_negative(["--omega", "--no-progress"], numeric) == ["--omega", "--no-progress"]
    out = tmp_path / "negative"
    argv = ["--omega", "-3.2,3.2", "--amplitude", "-1e0", "--T", "5", "--out", str(out)]
    assert cli.main([*argv, "--no-progress"]) == 0
    rows = sweeps.load_rows(out / "results.csv")
    assert sorted(r["omega"] for r in rows) == [-3.2, 3.2]
    assert all(r["status"] == "ok" and r["amplitude"] == -1.0 for r in rows)
    # cos is even: -omega is the same input, measured over the same period
    assert rows[0]["drift_rate"] == pytest.approx(rows[1]["drift_rate"], rel=1e-9)


def test_a_bad_model_file_is_refused_in_one_line(tmp_path, capsys) -> None:
    """A model file the plugin refuses (a negative density) is refused by the command line in
    one line that names the field, exit 2: the plugin's init warning, which says the same
    before MuJoCo's compiler fails, is not shown again; a malformed grid names the forms."""
    import warnings

    import mjcf

    text = mjcf.path("perpendicular").read_text()
    bad = tmp_path / "negative_density.xml"
    bad.write_text(text.replace('key="density" value="1.0"', 'key="density" value="-1"'))
    argv = ["--scenario", "mjcf", "--model", str(bad), "--drive", "eta1", "--omega", "3"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cli.main([*argv, "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], caught
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'density' must be a positive number" in err, err
    with pytest.raises(SystemExit):
        cli.main(["--omega", "2:4"])
    assert "start:stop:count, a comma list, or one value" in capsys.readouterr().err


def test_locked_out_is_refused(tmp_path, capsys) -> None:
    """While a sweep holds out/sweep.lock another is refused at once: one line, exit 2,
    nothing written; once the lock is free the same command runs."""
    out = tmp_path / "locked"
    out.mkdir()
    argv = ["--omega", "3.2", "--T", "5", "--out", str(out), "--no-progress"]
    with store.locked(out):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "in use by another sweep" in err, err
        assert f"pid {os.getpid()}" in err
        with pytest.raises(store.SweepLocked):
            sweeps.run_sweep({"omega": [3.2]}, out, numerics=NUMERICS, progress=False)
        assert sorted(p.name for p in out.iterdir()) == ["sweep.lock"]
    assert cli.main(argv) == 0


#: A sweep process that, before its rollout call number `at` (from 1), waits until the file `gate`
#: exists: it is surely still running (and holding the lock) until the test says so.
_GATED_SWEEP = """
import os, sys, time
from mujoco import rollout
real, calls = rollout.rollout, []
def gated(*args, **kwargs):
    calls.append(None)
    if len(calls) == int(sys.argv[2]):
        while not os.path.exists(sys.argv[1]):
            time.sleep(0.02)
    return real(*args, **kwargs)
rollout.rollout = gated
from comparisons.sweeps.cli import main
sys.exit(main(sys.argv[3:]))
"""
_ARGV = ["--omega", "2.6:3.6:10", "--k", "30,45", "--T", "10", "--chunk-size", "2"]
_ARGV += ["--threads", "1", "--no-progress"]


def _sweep_process(out: Path, gate: Path, at: int) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", _GATED_SWEEP, str(gate), str(at), *_ARGV, "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_rows(out: Path, proc: subprocess.Popen, count: int, timeout: float = 120) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if len(sweeps.load_rows(out / "results.csv")) >= count:
            return
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended first: {proc.stderr.read()[-2000:]}")
        time.sleep(0.05)
    pytest.fail("no rows appeared")


def _keys(rows):
    return [tuple(r[n] for n in sweeps.LINE_HOLD_PARAMETERS) for r in rows]


@pytest.mark.slow  # ~10 s: run with -m slow
def test_two_sweeps_into_one_out_and_kill_9_resume(tmp_path) -> None:
    """A second process sweeping into the same --out is refused (exit 2, one line) and the first
    finishes with each point once (today: 40 rows, 20 duplicates). Then kill -9 mid-sweep: the
    rows written stay, the kernel frees the lock, and resuming computes the rest: every point
    once, the same values as the uninterrupted sweep."""
    out = tmp_path / "shared"
    gate = tmp_path / "go"
    first = _sweep_process(out, gate, at=2)  # waits for the gate after its first chunk
    _wait_for_rows(out, first, 2)
    second = subprocess.run(
        [sys.executable, "-m", "comparisons.sweeps", *_ARGV, "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "in use by another sweep" in lines[0], second.stderr
    assert f"pid {first.pid}" in lines[0]
    gate.touch()
    assert first.wait(timeout=300) == 0, first.stderr.read()[-2000:]
    whole = sweeps.load_rows(out / "results.csv")
    assert len(whole) == 20 and len(set(_keys(whole))) == 20

    killed = tmp_path / "killed"
    proc = _sweep_process(killed, tmp_path / "never", at=3)  # blocked after two chunks
    _wait_for_rows(killed, proc, 4)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    kept = sweeps.load_rows(killed / "results.csv")
    assert len(kept) == 4 and len(set(_keys(kept))) == 4
    grid = {"omega": sweeps.parse_axis("2.6:3.6:10"), "k": [30.0, 45.0]}
    rest = sweeps.run_sweep(
        grid, killed, numerics=sweeps.Numerics(T=10.0), chunk_size=2, threads=1, progress=False
    )
    assert rest.skipped == len(kept) and rest.computed == 20 - len(kept)
    resumed = sweeps.load_rows(killed / "results.csv")
    assert len(resumed) == 20 and sorted(_keys(resumed)) == sorted(_keys(whole))
    values = {k: r["drift_rate"] for k, r in zip(_keys(whole), whole, strict=True)}
    assert all(values[k] == r["drift_rate"] for k, r in zip(_keys(resumed), resumed, strict=True))


def test_truncated_csv_recovers_and_reasons_round_trip(tmp_path) -> None:
    """A write cut short inside a flagged row drops that row only; the rerun computes exactly it
    again. Reasons with commas and quotes survive the CSV."""
    out = tmp_path / "truncated"
    grid = {"omega": [0.0, 3.2], "amplitude": [2.5, 3.0]}  # four invalid points
    sweeps.run_sweep(grid, out, numerics=NUMERICS, progress=False)
    text = (out / "results.csv").read_text()
    assert text.count("\n") == 5
    (out / "results.csv").write_text(text[: text.rfind("joint")])  # cut inside the last row
    assert len(sweeps.load_rows(out / "results.csv")) == 3
    again = sweeps.run_sweep(grid, out, numerics=NUMERICS, progress=False)
    assert again.computed == 1 and again.skipped == 3
    rows = sweeps.load_rows(out / "results.csv")
    assert len(rows) == 4 and len(set(_keys(rows))) == 4
    assert all(r["status"] == "invalid" and r["reason"] for r in rows)

    header = store.columns("line_hold")
    path = tmp_path / "quoted.csv"
    store.repair(path, header)
    row = chunk_module.flagged_row(_point(), NUMERICS, "line_hold", "failed", 'a, "b"\nc')
    writer = store.Writer(path, header)
    writer.write([row])
    writer.close()
    (loaded,) = sweeps.load_rows(path)
    assert loaded["reason"] == 'a, "b" c' and loaded["status"] == "failed"
