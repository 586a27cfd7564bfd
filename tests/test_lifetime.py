"""The plugin's per-data state lives and dies with its MjData: nothing accumulates in the process.

Each MjData of a fluid model gets an instance buffer of several kB (sizes, scratch, messages);
a leak of it would show as megabytes over a few thousand datas.
"""

from __future__ import annotations

import gc

import mujoco
import numpy as np
import psutil
import pytest
from helpers import kick, trajectory

import mjcf
from mjcf import builder


def rss() -> int:
    gc.collect()
    return psutil.Process().memory_info().rss


@pytest.mark.slow  # ~10 s: run with -m slow
def test_creating_and_destroying_datas_does_not_grow_memory() -> None:
    """About 4 s here (each MjData reads the declaration in Python)."""
    model = mjcf.load("line")
    for _ in range(200):  # warm up allocators and caches
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data)
    del data
    before = rss()
    for _ in range(2000):
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data)
        del data
    growth = rss() - before
    assert growth < 5e6, f"RSS grew by {growth / 1e6:.1f} MB over 2000 MjData"


def test_models_can_be_built_and_dropped_repeatedly() -> None:
    before = None
    for k in range(60):
        model = builder.build_model(builder.line(rho=1.0 + 0.01 * k))
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data)
        assert np.all(np.isfinite(data.qpos))
        del model, data
        if k == 9:
            before = rss()
    growth = rss() - before
    assert growth < 5e6, f"RSS grew by {growth / 1e6:.1f} MB over 50 models"


def test_data_outliving_its_python_model_reference_still_steps() -> None:
    """The bindings keep the model alive for its data; the plugin reads no freed model."""
    expected = trajectory(builder.build_model(builder.line(rho=1.5)), 300)
    data = kick(None, mujoco.MjData(builder.build_model(builder.line(rho=1.5))))
    gc.collect()
    builder.build_model(builder.planar())  # other allocations where the model was
    np.testing.assert_array_equal(trajectory(data.model, 300, data), expected)
