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


EXIT_SCRIPT = """
import mujoco
import hydro_plugin  # noqa: F401
from mjcf import builder, fluid, schema


def build():
    spec = mujoco.MjSpec()
    spec.option.gravity = [0, 0, 0]
    plugin = fluid.declare_fluid(spec, 1.0, "exact")
    plugin.config = {**plugin.config, schema.WALLS: "floor", schema.TOLERANCE: "1e-5"}
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 1],
                            contype=0, conaffinity=0)
    for name, pos in (("s1", [0, 0, 1.1]), ("s2", [3, 0, 1.5])):
        body = spec.worldbody.add_body(name=name, pos=pos, mass=2.0, ipos=[0, 0, 0],
                                       inertia=[0.8] * 3, explicitinertial=True)
        body.add_joint(name="z_" + name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1, 0, 0], contype=0,
                      conaffinity=0)
        fluid.tag_fluid_sphere(body)
        builder.add_ballast(body, 1.0, 1.0)
    return spec.compile()


model = build()
data = mujoco.MjData(model)
mujoco.mj_step(model, data, 20)
print("stepped")
"""


def test_an_mjdata_deleted_at_interpreter_exit_exits_cleanly(tmp_path) -> None:
    """An MjData left to the interpreter's exit is destroyed after the plugin's Python modules
    are gone: the plugin's destroy must read nothing they own. (This script, spheres by a wall
    under variant exact, exited with a segfault, status -11, when the mjData's plugin_data
    offset lived in a numpy array of the access module.)"""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "exit.py"
    script.write_text(EXIT_SCRIPT)
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300,
        cwd=Path(__file__).resolve().parents[1], env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "stepped" in done.stdout


def test_the_plugin_data_offset_lives_outside_python() -> None:
    """The deterministic half of the test above (reading freed memory crashes only sometimes;
    the script above did here, every time, on the code before): the compiled code's symbol for
    the plugin_data offset resolves to memory allocated by MuJoCo (mju_malloc, never freed), not
    to a Python object's, and holds the offset."""
    import ctypes

    import llvmlite.binding as llvm

    from hydro_plugin.engine import access, layout

    address = llvm.address_of_symbol(access.SYMBOL)
    assert address == access.PLUGIN_DATA_OFFSET_ADDRESS
    assert ctypes.c_int64.from_address(address).value == layout.offset("mjData", "plugin_data")
