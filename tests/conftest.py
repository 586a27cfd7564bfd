"""Shared test configuration.

The fluid is an engine plugin that each model declares, so there is no process-wide state to
reset between test modules. What is checked instead: no test module leaves a process-wide
MuJoCo passive callback behind (the plugin never sets one; the old design did).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

#: Fraction of the paper's simulated time at which the default suite runs the main job.
MAIN_JOB_HORIZON = 0.25


@pytest.fixture(autouse=True, scope="module")
def _no_passive_callback_left_set():  # noqa: ANN202
    assert mujoco.get_mjcb_passive() is None, "a passive callback was set before this module"
    yield
    left = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(None)
    assert left is None, f"this test module left a passive callback set: {left!r}"


@pytest.fixture
def mujoco_warnings():  # noqa: ANN201
    """The messages MuJoCo warns with (mju_warning) while the test runs."""
    got: list[str] = []
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(got.append)
    yield got
    mujoco.set_mju_user_warning(old)


@pytest.fixture(scope="session")
def main_job(tmp_path_factory) -> tuple[Path, dict]:
    """The main job (``python -m comparisons``, its scenarios on one worker process per CPU) run
    once per session at MAIN_JOB_HORIZON: its output directory and every scenario's
    ScenarioResult by name, so the tests of single scenarios read the same run instead of
    running them again."""
    from comparisons import __main__ as cli
    from comparisons.runner import default_jobs

    out = tmp_path_factory.mktemp("results")
    names = list(cli.SCENARIOS)
    status, results = cli.run(out, names, MAIN_JOB_HORIZON, default_jobs(len(names)))
    assert status == 0, (out / "report.md").read_text()
    return out, {result.name: result for result in results}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``make test`` runs ``-n 2 --dist loadgroup``) the tests that read the
    session's main job go to one worker, so the job runs once."""
    for item in items:
        if "main_job" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("main_job"))
