"""Shared test configuration.

The fluid is an engine plugin that each model declares, so there is no process-wide state to
reset between test modules. What is checked instead: no test module leaves a process-wide
MuJoCo passive callback behind (the plugin never sets one; the old design did).
"""

from __future__ import annotations

import mujoco
import pytest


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
