"""The main job end to end (short horizons): every scenario meets its tolerances, the figures and
the report are written, and results/metrics.json keeps its contract."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from comparisons import __main__ as cli
from comparisons import scenarios

TRAJECTORY = {"fig2": False, "fig5": False, "fig8": True, "fig10": True}  # name: planar
BODE = ("fig3", "fig4", "fig7")


@pytest.fixture(scope="module")
def results(main_job) -> Path:
    """The output directory of the session's main job (tests/conftest.py, horizon 0.25)."""
    return main_job[0]


def test_every_scenario_meets_its_tolerances(results: Path) -> None:
    metrics = json.loads((results / "metrics.json").read_text())
    assert set(metrics) == set(scenarios.SCENARIOS)
    for name, entry in metrics.items():
        for key, m in entry["metrics"].items():
            assert m["ok"] and m["value"] <= m["tolerance"], (name, key, m)


def test_figures_and_report(results: Path) -> None:
    report = (results / "report.md").read_text()
    for name in scenarios.SCENARIOS:
        assert (results / f"{name}.png").stat().st_size > 10_000
        assert f"![{name}]({name}.png)" in report
    assert "| scenario | metric | value | tolerance | ok |" in report


@pytest.mark.parametrize("name", sorted(TRAJECTORY))
def test_metrics_json_trajectory_contract(results: Path, name: str) -> None:
    entry = json.loads((results / "metrics.json").read_text())[name]
    t = np.array(entry["t"])
    np.testing.assert_allclose(t, 0.5 * np.arange(len(t)))  # every 0.5 s from 0
    keys = ["x1", "x2"] + (["y1", "y2"] if TRAJECTORY[name] else [])
    for model in ("mujoco", "reference", "averaged"):
        assert sorted(entry[model]) == sorted(keys), model
        for key in keys:
            assert len(entry[model][key]) == len(t)
            assert np.all(np.isfinite(entry[model][key]))
    assert entry["parameters"]["rho"] == 1.0 and len(entry["parameters"]["spheres"]) == 2
    assert len(entry["initial_state"]["qpos"]) == len(entry["initial_state"]["joints"])
    # the MuJoCo and reference samples are the same motion
    assert np.abs(np.array(entry["mujoco"]["x1"]) - np.array(entry["reference"]["x1"])).max() < 2e-3


@pytest.mark.parametrize("name", BODE)
def test_metrics_json_bode_contract(results: Path, name: str) -> None:
    entry = json.loads((results / "metrics.json").read_text())[name]
    w = np.array(entry["w"])
    assert w[0] == pytest.approx(0.1) and w[-1] == pytest.approx(10.0)
    for model in ("analytic", "mujoco"):
        mag, phase = np.array(entry[model]["mag"]), np.array(entry[model]["phase"])
        assert mag.shape == phase.shape == w.shape
        assert np.all(mag[np.isfinite(mag)] >= 0)  # absolute magnitude, not dB
        assert np.all(np.abs(phase) <= 2 * np.pi)  # radians


def _result(name: str, value: float, tolerance: float) -> scenarios.ScenarioResult:
    """A scenario result with one metric and nothing else, for the command line's tests."""
    metric = scenarios.Metric(value, tolerance, f"{name}'s metric")
    return scenarios.ScenarioResult(name, name, {"e": metric}, figure=None, data={})


def test_exit_status_is_1_when_a_comparison_fails(tmp_path: Path, monkeypatch) -> None:
    def failing(out, progress=None, horizon=1.0):
        return _result("broken", 1.0, 0.5)  # an error above its tolerance

    monkeypatch.setitem(scenarios.SCENARIOS, "broken", failing)
    monkeypatch.setattr(cli, "SCENARIOS", scenarios.SCENARIOS)
    assert cli.main(["--out", str(tmp_path), "--scenario", "broken"]) == 1
    assert "**NO**" in (tmp_path / "report.md").read_text()


def test_help_and_list(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    assert "--out" in capsys.readouterr().out
    assert cli.main(["--list"]) == 0
    assert "fig10" in capsys.readouterr().out


def test_compared_windows_are_the_ones_run(results: Path) -> None:
    """Labels name the window actually compared: a quarter horizon runs fig2 to t = 25."""
    rows = [line for line in (results / "report.md").read_text().splitlines() if "| fig2 |" in line]
    position = next(line for line in rows if "max position error" in line)
    assert "t <= 25" in position and "t <= 60" not in position


def test_progress_bar_shows_whole_counts(tmp_path: Path, monkeypatch, capsys) -> None:
    """Scenarios report fractions; the bar shows a percentage and whole scenario counts."""
    monkeypatch.setenv("TQDM_MININTERVAL", "0")  # draw every update

    def stepping(out, progress=None, horizon=1.0):
        for fraction in (0.1, 0.35, 0.7583333333333306):
            progress(fraction)
        return _result("stepping", 0.0, 1.0)

    monkeypatch.setattr(cli, "SCENARIOS", {"one": stepping, "two": stepping})
    assert cli.main(["--out", str(tmp_path), "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert "100%" in err and "2/2" in err
    assert not re.search(r"\d\.\d+/\d", err), err  # no float counts such as 1.758/2


def _never(out, progress=None, horizon=1.0):
    raise AssertionError("a scenario ran although --out cannot be written")


@pytest.mark.parametrize("case", ["file", "under_file", "denied", "chmod"])
def test_unwritable_out_fails_in_one_line_before_any_work(
    tmp_path: Path, monkeypatch, capsys, case: str
) -> None:
    """Today a raw OSError traceback, sometimes after the first scenario."""
    import os
    import tempfile

    monkeypatch.setattr(cli, "SCENARIOS", {"never": _never})
    regular = tmp_path / "regular"
    regular.write_text("not a directory")
    out = {"file": regular, "under_file": regular / "sub"}.get(case, tmp_path / "ro")
    if case == "denied":  # what a read-only or foreign directory answers
        out.mkdir()

        def denied(*args, **kwargs):
            raise PermissionError(13, "Permission denied")

        monkeypatch.setattr(tempfile, "mkstemp", denied)
    if case == "chmod":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only directories")
        out.mkdir()
        out.chmod(0o500)
    try:
        assert cli.main(["--out", str(out)]) == 2
    finally:
        if out.is_dir():
            out.chmod(0o700)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and str(out) in err, err


def test_results_are_kept_per_scenario_on_crash_and_full_disk(tmp_path: Path, monkeypatch, capsys):
    """After each scenario metrics.json and report.md hold what is finished, written atomically:
    a later scenario that crashes, or a disk that fills up, leaves them whole."""
    import errno

    monkeypatch.setattr(cli, "SCENARIOS", {"one": lambda *a, **k: _result("one", 0.0, 1.0)})

    def crashing(out, progress=None, horizon=1.0):
        raise RuntimeError("boom")

    monkeypatch.setitem(cli.SCENARIOS, "two", crashing)
    # 3, not 1: a scenario that did not run is not a comparison outside its tolerance
    assert cli.main(["--out", str(tmp_path / "crash"), "--jobs", "1"]) == 3
    assert set(json.loads((tmp_path / "crash" / "metrics.json").read_text())) == {"one"}
    report = (tmp_path / "crash" / "report.md").read_text()
    assert "| one |" in report and "| two | failed to run: RuntimeError: boom |" in report
    captured = capsys.readouterr()
    assert "scenario two failed to run" in captured.err and "raise RuntimeError" in captured.err
    assert "[FAIL] two: failed to run" in captured.out

    full = {"now": False}
    real_write = Path.write_text

    def write_text(self, text, *args, **kwargs):
        if full["now"]:
            real_write(self, text[: len(text) // 2], *args, **kwargs)
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real_write(self, text, *args, **kwargs)

    def filling(out, progress=None, horizon=1.0):
        full["now"] = True
        return _result("two", 0.0, 1.0)

    monkeypatch.setitem(cli.SCENARIOS, "two", filling)
    monkeypatch.setattr(Path, "write_text", write_text)
    out = tmp_path / "full"
    assert cli.main(["--out", str(out), "--jobs", "1"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and err[0].startswith("error: ") and "No space left" in err[0], err
    monkeypatch.setattr(Path, "write_text", real_write)
    assert set(json.loads((out / "metrics.json").read_text())) == {"one"}
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.md"]  # no temp files


def test_a_failure_before_ctrl_c_is_in_the_report(tmp_path: Path, monkeypatch) -> None:
    """report.md is rewritten after every scenario with the failures so far: a scenario that
    failed stays listed when Ctrl-C ends the job before its end (exit status 130)."""

    def crashing(out, progress=None, horizon=1.0):
        raise RuntimeError("boom")

    def interrupted(out, progress=None, horizon=1.0):
        raise KeyboardInterrupt

    table = {"one": lambda *a, **k: _result("one", 0.0, 1.0), "two": crashing, "three": interrupted}
    monkeypatch.setattr(cli, "SCENARIOS", table)
    assert cli.main(["--out", str(tmp_path), "--jobs", "1"]) == 130
    report = (tmp_path / "report.md").read_text()
    assert "| one |" in report and "| two | failed to run: RuntimeError: boom |" in report


def test_a_metric_that_compared_nothing_fails(tmp_path: Path, capsys) -> None:
    """A window with fewer than two samples after t = 0 cannot fail, so it does not pass: today
    a tiny horizon printed [ok] with a value such as 6.75e-07."""
    assert not scenarios.Metric(1e-9, 1e-3, "x", compared=1).ok
    assert not scenarios.Metric(1e-9, 1e-3, "x", compared=0).ok
    assert scenarios.Metric(1e-9, 1e-3, "x", compared=2).ok
    assert scenarios.Metric(1e-9, 1e-3, "x").ok  # not a sampled comparison
    assert cli.main(["--out", str(tmp_path), "--scenario", "fig10", "--horizon", "0.0005"]) == 1
    out = capsys.readouterr().out
    assert "[FAIL] fig10" in out and "nothing compared (1 sample(s) after t = 0)" in out
    assert "t <= 0.05" in out
    entry = json.loads((tmp_path / "metrics.json").read_text())["fig10"]["metrics"]
    assert entry["mujoco_vs_reference"]["ok"] is False
    assert entry["mujoco_vs_reference"]["compared"] == 1
    assert "nothing compared" in (tmp_path / "report.md").read_text()


def broken_scenario(out, progress=None, horizon=1.0):
    """A scenario that fails in a worker process (module level: a worker imports it by name)."""
    raise RuntimeError("boom in a worker")


def test_worker_processes_give_the_same_results_as_one_process(main_job, tmp_path) -> None:
    """The session's main job ran its scenarios on worker processes; fig3 and fig4 run here, one
    after the other, give the same metrics.json entries, bit for bit."""
    out = tmp_path / "here"
    out.mkdir()
    status, _ = cli.run(out, ["fig3", "fig4"], 0.25, jobs=1)
    assert status == 0
    here = json.loads((out / "metrics.json").read_text())
    workers = json.loads((main_job[0] / "metrics.json").read_text())
    assert here == {name: workers[name] for name in ("fig3", "fig4")}


def dying_scenario(out, progress=None, horizon=1.0):
    """A scenario whose worker process dies at once (as from a crash in compiled code)."""
    import os

    os._exit(3)


DIES_ON_IMPORT = """
import multiprocessing, os

if multiprocessing.parent_process() is not None:  # in a worker: a module that cannot load
    os._exit(4)


def scenario(out, progress=None, horizon=1.0):
    raise AssertionError("never run")
"""


def test_failing_scenarios_in_workers_keep_the_others(tmp_path, monkeypatch, capsys) -> None:
    """Scenarios that raise on a worker, or whose worker dies (before it sends anything, or
    while it imports the scenario's module), do not stop the others, in one job: each is
    reported with its own reason, a new worker takes the rest after each death, the good
    scenarios finish and are kept on disk, and the job exits with status 3, which a failed
    comparison (status 1) does not give (no wait for ever)."""
    import importlib

    (tmp_path / "dies_on_import.py").write_text(DIES_ON_IMPORT)
    monkeypatch.syspath_prepend(str(tmp_path))
    broken = {
        "raises": (broken_scenario, "boom in a worker"),
        "dies": (dying_scenario, "ended without a result (exit code 3"),
        "dies_on_import": (
            importlib.import_module("dies_on_import").scenario,
            "ended without a result (exit code 4",
        ),
    }
    for name, (scenario, _) in broken.items():
        monkeypatch.setitem(scenarios.SCENARIOS, name, scenario)
    names = ["fig3", "raises", "dies", "dies_on_import", "fig4"]
    options = [word for name in names for word in ("--scenario", name)]
    status = cli.main(["--out", str(tmp_path), "--jobs", "2", "--horizon", "0.25", *options])
    assert status == 3
    err = capsys.readouterr().err
    report = (tmp_path / "report.md").read_text()
    for name, (_, message) in broken.items():
        assert message in err
        assert f"| {name} | failed to run: " in report
    assert set(json.loads((tmp_path / "metrics.json").read_text())) == {"fig3", "fig4"}
    assert (tmp_path / "fig4.png").stat().st_size > 10_000


def test_jobs_must_be_positive(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--jobs", "0"])
    assert exit_.value.code == 2
    assert "--jobs must be at least 1" in capsys.readouterr().err


@pytest.mark.slow
def test_ctrl_c_stops_the_workers_and_keeps_what_finished(tmp_path) -> None:
    """SIGINT to the main job while a worker runs: exit status 130, the finished scenario kept on
    disk, and no worker process left behind."""
    import os
    import signal
    import subprocess
    import sys
    import time

    psutil = pytest.importorskip("psutil")
    job = subprocess.Popen(
        [sys.executable, "-m", "comparisons", "--out", str(tmp_path), "--jobs", "2",
         "--horizon", "0.25", "--scenario", "fig3", "--scenario", "swimmer3"],
        cwd=Path(__file__).resolve().parents[1], env={**os.environ, "MPLBACKEND": "Agg"},
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    metrics = tmp_path / "metrics.json"
    deadline = time.monotonic() + 300
    while not (metrics.exists() and "fig3" in metrics.read_text()):
        assert job.poll() is None and time.monotonic() < deadline, job.stderr.read().decode()
        time.sleep(0.2)
    workers = psutil.Process(job.pid).children(recursive=True)
    assert workers, "the scenarios run on worker processes"
    job.send_signal(signal.SIGINT)  # (to the main process only)
    status = job.wait(timeout=60)
    err = job.stderr.read().decode()
    # (a run of `make test-slow` once saw status 0 here; it did not recur in 9 tries, with and
    # without load: what the job said and had written then is what to look at)
    assert status == 130, (status, sorted(json.loads(metrics.read_text())), err[-2000:])
    assert "interrupted" in err
    assert set(json.loads(metrics.read_text())) == {"fig3"}
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, alive


def test_the_reference_runs_on_to_its_own_contact_after_mujoco_stops() -> None:
    """Fig. 2's spheres touch at t = 78.47 in both runs; MuJoCo stops at its contact, a hair
    before the reference's, whose contact time must still be found (it was reported as none)
    while the compared samples stay MuJoCo's."""
    from comparisons.paper_inputs import fig2_inputs
    from comparisons.scenarios.trajectory_runs import simulate
    from mjcf import builder

    tr = simulate(builder.line(), fig2_inputs(), 100.0, None, with_averaged=False)
    assert tr.mujoco.contact_time is not None
    assert tr.reference.contact_time == pytest.approx(tr.mujoco.contact_time, abs=0.01)
    assert len(tr.reference.t) == len(tr.mujoco.t)
