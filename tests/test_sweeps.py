"""Parameter sweeps (comparisons.sweeps): CSV and heatmap, resume, agreement with plain rollouts,
threads against serial, a Dask LocalCluster against the local run (in-process and through the
command line's --scheduler), Ctrl-C, and another grid sent to the same output directory."""

from __future__ import annotations

import csv
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from comparisons import sweeps, transfer
from comparisons.inputs import Sinusoid
from comparisons.mujoco_rollout import rollout
from mjcf import builder

GRID = {"omega": [2.6, 3.2, 3.6], "k": [30.0, 45.0]}
NUMERICS = sweeps.Numerics(T=10.0)
MEASURED = ("drift_rate", "d_start", "d_end", "contact_time", "xi2_max", "band_lo", "band_hi")


def _values(rows, names=MEASURED):
    """Measured values by point, NaN-safe for comparisons with ==."""
    return {
        tuple(row[n] for n in sweeps.LINE_HOLD_PARAMETERS): tuple(
            "nan" if isinstance(row[n], float) and math.isnan(row[n]) else row[n] for n in names
        )
        for row in rows
    }


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "full"
    result = sweeps.run_sweep(GRID, out, numerics=NUMERICS, chunk_size=4, progress=False)
    return out, result


def test_grid_writes_csv_and_heatmap(full) -> None:
    out, result = full
    assert result.computed == 6 and result.skipped == 0 and len(result.rows) == 6
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    assert {"omega", "k", "damping", "mu2", "d0", "amplitude", "drift_rate", "wall_s"} <= set(
        rows[0]
    )
    assert {(float(r["omega"]), float(r["k"])) for r in rows} == {
        (w, k) for w in GRID["omega"] for k in GRID["k"]
    }
    assert all(math.isfinite(float(r["drift_rate"])) for r in rows)
    assert (out / "heatmap.png").stat().st_size > 10_000
    assert result.figures == [out / "heatmap.png"]
    # the band columns are transfer.attraction_band of the point's configuration
    row = result.rows[0]
    band = transfer.attraction_band(builder.line_compliant(k=row["k"]), 0.0)
    assert (row["band_lo"], row["band_hi"]) == pytest.approx(band, rel=1e-12)


def test_rerun_recomputes_nothing(full) -> None:
    out, first = full
    again = sweeps.run_sweep(GRID, out, numerics=NUMERICS, progress=False)
    assert again.computed == 0 and again.skipped == 6
    assert _values(again.rows) == _values(first.rows)
    assert len(sweeps.load_rows(out / "results.csv")) == 6


def test_interrupted_sweep_resumes_with_the_rest(full, tmp_path) -> None:
    _, first = full
    out = tmp_path / "resumed"
    half = sweeps.run_sweep(GRID, out, numerics=NUMERICS, chunk_size=2, limit=3, progress=False)
    assert half.computed == 3 and len(sweeps.load_rows(out / "results.csv")) == 3
    # a write cut short leaves a partial line: it is dropped, not read as a point
    with (out / "results.csv").open("a") as f:
        f.write("3.6,45.0,0.0,5.0")
    rest = sweeps.run_sweep(GRID, out, numerics=NUMERICS, chunk_size=2, progress=False)
    assert rest.computed == 3 and rest.skipped == 3
    assert len(sweeps.load_rows(out / "results.csv")) == 6
    assert _values(rest.rows) == _values(first.rows)


def test_drift_sign_agrees_with_plain_rollout() -> None:
    """omega = 3.2 attracts, 3.6 repels (k = 45): the sweep's rows against comparisons'
    rollout of the same model, which sets the servo from its control callback."""
    numerics = sweeps.Numerics(T=20.0)
    points = sweeps.points(grid={"omega": [3.2, 3.6]})
    rows = sweeps.run_chunk(points, numerics, threads=2)
    for point, row in zip(points, rows, strict=True):
        model = builder.build_model(sweeps.line_hold_config(point, numerics))
        run = rollout(model, {"xi1": Sinusoid(1.0, point["omega"])}, numerics.T)
        d = run.joint("x2") - run.joint("x1")
        plain = sweeps.drift_rate(d, numerics.timestep, point["omega"])
        assert row["drift_rate"] == pytest.approx(plain, rel=1e-6)
        lagged = sweeps.drift_rate(run.separation, numerics.timestep, point["omega"])
        assert np.sign(lagged) == np.sign(row["drift_rate"])
    assert rows[0]["drift_rate"] < 0 < rows[1]["drift_rate"]
    lo, hi = rows[0]["band_lo"], rows[0]["band_hi"]
    assert lo < 3.2 < hi < 3.6  # and both agree with the analytic band


def test_threads_and_chunking_do_not_change_results(full) -> None:
    _, first = full
    points = sweeps.points(grid=GRID)
    serial = sweeps.run_chunk(points, NUMERICS, threads=1)
    threaded = sweeps.run_chunk(points, NUMERICS, threads=2)
    assert _values(serial) == _values(threaded) == _values(first.rows)


def test_a_chunk_of_different_models_gives_each_point_its_own_row() -> None:
    """Points of four models (k, d0, mu2, damping) in one chunk share one scratch MjData, the
    rollout's threads and per-model measurement set-up; each point's row is the one it gets
    alone, from a fresh process state (a chunk of one), and each model keeps its own band."""
    base = sweeps.LINE_HOLD_PARAMETERS
    points = [
        {**base, "k": 30.0},
        {**base, "k": 30.0, "omega": 3.6},
        {**base, "d0": 9.0, "omega": 2.8},
        {**base, "mu2": 3.0, "damping": 0.3},
        {**base, "k": 60.0, "d0": 7.0, "omega": 3.4},
    ]
    together = sweeps.run_chunk(points, NUMERICS, threads=2)
    for point, row in zip(points, together, strict=True):
        sweeps.clear_models()
        alone = sweeps.run_chunk([point], NUMERICS, threads=1)[0]
        assert row["status"] == alone["status"] == "ok"
        assert _values([row]) == _values([alone])
    bands = {(r["band_lo"], r["band_hi"]) for r in together}
    assert len(bands) == 4 and together[0]["band_lo"] == together[1]["band_lo"]


def test_dask_local_cluster_matches_local_run(full) -> None:
    distributed = pytest.importorskip("distributed")
    out, first = full
    target = out.parent / "dask"
    shutil.rmtree(target, ignore_errors=True)
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        result = sweeps.run_sweep(
            GRID, target, numerics=NUMERICS, chunk_size=2, executor=client, progress=False
        )
    assert result.computed == 6
    assert _values(result.rows) == _values(first.rows)
    assert _values(sweeps.load_rows(target / "results.csv")) == _values(first.rows)


def test_grid_parsing_and_command_line(tmp_path, capsys) -> None:
    assert sweeps.parse_axis("2:4:5") == [2.0, 2.5, 3.0, 3.5, 4.0]
    assert sweeps.parse_axis("1,2.5") == [1.0, 2.5]
    assert sweeps.parse_axis("3.2") == [3.2]
    with pytest.raises(ValueError, match="no parameter"):
        sweeps.points(grid={"omegaa": [1.0]})
    code = sweeps.main(
        ["--omega", "3.0,3.4", "--T", "6", "--out", str(tmp_path / "cli"), "--no-progress"]
    )
    assert code == 0
    assert "2 points (2 computed" in capsys.readouterr().out
    assert (tmp_path / "cli" / "heatmap.png").exists()  # one swept parameter: a line plot
    with pytest.raises(SystemExit) as exit_info:
        sweeps.main(["--help"])
    assert exit_info.value.code == 0


def test_drift_rate_of_a_known_signal() -> None:
    h, omega = 1e-3, 3.0
    t = h * np.arange(20001)
    d = 8.0 - 0.01 * t + 0.3 * np.cos(omega * t + 0.4)
    assert sweeps.drift_rate(d, h, omega) == pytest.approx(-0.01, rel=1e-3)
    assert math.isnan(sweeps.drift_rate(d[:1000], h, omega))


def test_another_grid_into_the_same_out_is_refused(full, capsys) -> None:
    """A different grid or other numerics in an existing --out: a clear error, files untouched;
    the same grid in another order is the same sweep (resumed, nothing to compute)."""
    out, _ = full
    csv_before = (out / "results.csv").read_bytes()
    heatmap_before = (out / "heatmap.png").read_bytes()
    for grid, numerics in (
        ({"omega": [3.2]}, sweeps.Numerics(T=8.0)),
        ({"omega": [2.0, 3.0], "k": [45.0]}, NUMERICS),
        (GRID, sweeps.Numerics(T=10.0, timestep=5e-4)),
    ):
        with pytest.raises(sweeps.SweepMismatch, match="another --out"):
            sweeps.run_sweep(grid, out, numerics=numerics, progress=False)
    code = sweeps.main(["--omega", "3.2", "--T", "8", "--out", str(out), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "another --out" in err and str(out) in err
    assert (out / "results.csv").read_bytes() == csv_before
    assert (out / "heatmap.png").read_bytes() == heatmap_before
    same = {"k": GRID["k"][::-1], "omega": GRID["omega"][::-1]}
    again = sweeps.run_sweep(same, out, numerics=NUMERICS, progress=False)
    assert again.computed == 0 and again.skipped == 6


def test_ctrl_c_stops_cleanly_keeps_rows_and_plots(tmp_path, monkeypatch, capsys) -> None:
    """A KeyboardInterrupt during the second chunk: exit status 130, one line saying how to
    resume, the first chunk's rows kept, the heatmap drawn; rerunning computes the rest."""
    from mujoco import rollout as mj_rollout

    real = mj_rollout.rollout
    calls = []

    def interrupted_second_call(*args, **kwargs):
        calls.append(None)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(mj_rollout, "rollout", interrupted_second_call)
    out = tmp_path / "interrupted"
    argv = ["--omega", "3.0,3.2,3.4", "--k", "40,45", "--T", "5", "--chunk-size", "3"]
    argv += ["--out", str(out), "--no-progress"]
    try:
        code = sweeps.main(argv)
    except KeyboardInterrupt:
        pytest.fail("the KeyboardInterrupt escaped the command line")
    captured = capsys.readouterr()
    assert code == 130
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "interrupted" in lines[0] and "again" in lines[0] and "Traceback" not in captured.err
    assert len(sweeps.load_rows(out / "results.csv")) == 3
    assert (out / "heatmap.png").stat().st_size > 10_000
    monkeypatch.setattr(mj_rollout, "rollout", real)
    assert sweeps.main(argv) == 0
    assert "6 points (3 computed" in capsys.readouterr().out


@pytest.mark.slow  # ~10 s: run with -m slow
def test_scheduler_command_line_on_worker_processes(tmp_path) -> None:
    """``python -m comparisons.sweeps --scheduler ADDR`` against worker processes: the submitted
    work pickles (nothing of the command line's __main__ goes with it) and matches a local run."""
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "scheduled"
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        proc = subprocess.run(
            [sys.executable, "-m", "comparisons.sweeps", "--omega", "3.0,3.4", "--T", "5"]
            + ["--out", str(out), "--no-progress", "--threads", "1"]
            + ["--scheduler", cluster.scheduler_address],
            capture_output=True,
            text=True,
            timeout=600,
        )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "2 points (2 computed" in proc.stdout
    local = sweeps.run_chunk(sweeps.points(grid={"omega": [3.0, 3.4]}), sweeps.Numerics(T=5.0), 1)
    assert _values(sweeps.load_rows(out / "results.csv")) == _values(local)


def test_a_named_pair_is_measured_and_a_clamped_servo_is_refused(tmp_path) -> None:
    """The mjcf scenario: the pair named by ``pair`` (here in the other order) gives the same
    drift as the default first two spheres; an amplitude whose servo control the drive's
    ctrlrange would clamp, or a servo whose force is limited (forcerange -2..2 clipped this
    point's drift from 2.6e-5 to 4.8e-3), is ``invalid`` with the reason, not a row of another
    experiment."""
    import mjcf

    text = mjcf.path("line").read_text()
    grid = {"omega": [3.2], "amplitude": [0.25]}
    numerics = sweeps.Numerics(T=5.0)
    rows = {}
    for pair in (None, ("sphere2", "sphere1")):
        model = sweeps.ModelFile(str(mjcf.path("line")), pair=pair)
        out = tmp_path / str(pair)
        run = sweeps.run_sweep(grid, out, numerics=numerics, scenario="mjcf", model=model,
                               progress=False)  # fmt: skip
        rows[pair] = run.rows
    assert [r["status"] for rs in rows.values() for r in rs] == ["ok", "ok"]
    assert rows[None][0]["drift_rate"] == rows[("sphere2", "sphere1")][0]["drift_rate"]

    servo = '<general name="servo_xi1"'
    assert servo in text
    clamped = tmp_path / "clamped.xml"
    clamped.write_text(text.replace(servo, servo + ' ctrlrange="-0.3 0.3"', 1))
    grid = {"omega": [3.2], "amplitude": [0.25, 1.0]}
    result = sweeps.run_sweep(grid, tmp_path / "clamped", numerics=numerics, scenario="mjcf",
                              model=str(clamped), progress=False)  # fmt: skip
    ok, refused = result.rows
    assert ok["status"] == "ok" and ok["drift_rate"] == rows[None][0]["drift_rate"]
    assert refused["status"] == "invalid"
    assert "beyond servo_xi1's ctrlrange [-0.3, 0.3]: MuJoCo would clamp it" in refused["reason"]
    forced = tmp_path / "forced.xml"
    forced.write_text(text.replace(servo, servo + ' forcerange="-2 2"', 1))
    (row,) = sweeps.run_sweep({"omega": [3.2], "amplitude": [0.25]}, tmp_path / "forced",
                              numerics=numerics, scenario="mjcf", model=str(forced),
                              progress=False).rows  # fmt: skip
    assert row["status"] == "invalid" and "servo_xi1 has a force limit" in row["reason"]
