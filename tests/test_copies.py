"""Copies of models and data with the fluid: the copy carries the fluid and continues the run.

copy.copy / copy.deepcopy / pickle of MjModel and MjData, mj_copyData, the full-physics state
vector, and MjSpec round trips (from_file, to_xml) are each compared with the original's run.
"""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from helpers import FULLPHYSICS, bare_model, kick, state, trajectory

import hydro_plugin
import mjcf
from mjcf import builder
from mjcf.spring_spheres import spring_spheres_xml

NSTEP = 300
MODELS = {
    "line": mjcf.load("line"),
    "line_compliant_rk4": builder.build_model(
        builder.line_compliant(damping=0.7, integrator="rk4")
    ),
    "planar": mjcf.load("planar"),
}


@pytest.mark.parametrize(
    "how", ["copy", "deepcopy", "pickle"], ids=["copy.copy", "copy.deepcopy", "pickle"]
)
def test_copied_models_keep_the_fluid(how: str) -> None:
    model = MODELS["line"]
    clone = {
        "copy": copy.copy,
        "deepcopy": copy.deepcopy,
        "pickle": lambda m: pickle.loads(pickle.dumps(m)),
    }[how](model)
    assert clone.nplugin == 1
    np.testing.assert_array_equal(trajectory(clone, NSTEP), trajectory(model, NSTEP))


def _copied(model: mujoco.MjModel, data: mujoco.MjData, how: str) -> mujoco.MjData:
    """A copy of `data` made by copy.copy, copy.deepcopy, pickle or mj_copyData (into a new
    MjData)."""
    if how == "mj_copyData":
        clone = mujoco.MjData(model)
        mujoco.mj_copyData(clone, model, data)
        return clone
    if how == "pickle":
        return pickle.loads(pickle.dumps(data))
    return getattr(copy, how)(data)


@pytest.mark.parametrize("how", ["copy", "deepcopy", "pickle", "mj_copyData"])
def test_copied_data_continues_the_same_run(how: str) -> None:
    model = MODELS["line_compliant_rk4"]
    data = kick(model, mujoco.MjData(model))
    trajectory(model, 50, data)
    continued = trajectory(model, 100, _copied(model, data, how))
    np.testing.assert_array_equal(continued, trajectory(model, 100, data))


_PICKLED_DATA = """
import gc, pickle, sys
import mujoco, numpy as np
model = mujoco.MjModel.from_xml_path(sys.argv[1])
a = mujoco.MjData(model)
a.qvel[:] = 0.3
b = pickle.loads(pickle.dumps(a))
if list(b.plugin_data) == list(a.plugin_data):
    print("the copy's plugin_data points to the original's buffer", file=sys.stderr, flush=True)
for _ in range(100):
    mujoco.mj_step(model, a)
    b.ctrl[:] = 0.5
    mujoco.mj_step(model, b)
del b
gc.collect()
for _ in range(10):
    mujoco.mj_step(model, a)
del a
gc.collect()
print("ok")
"""


def test_pickled_data_owns_its_plugin_state() -> None:
    """An unpickled MjData steps on its own and both can be freed (run apart: a shared plugin
    buffer would be freed twice and abort the process)."""
    proc = subprocess.run(
        [sys.executable, "-c", _PICKLED_DATA, str(mjcf.path("line"))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", (
        f"exit status {proc.returncode}: {proc.stderr[-2000:]}"
    )


def test_mjspec_round_trips_keep_the_fluid() -> None:
    model = MODELS["line"]
    spec = mujoco.MjSpec.from_file(str(mjcf.path("line")))
    np.testing.assert_array_equal(trajectory(spec.compile(), NSTEP), trajectory(model, NSTEP))
    xml = spec.to_xml()
    again = mujoco.MjModel.from_xml_string(xml)
    assert again.nplugin == 1
    fluid = hydro_plugin.check(again)
    assert (fluid.rho, fluid.variant) == (1.0, "paper")
    np.testing.assert_array_equal(fluid.radii, [2.0, 2.0])
    # to_xml writes six significant digits (body masses move by ~3e-6 relative): the fluid is
    # kept, the trajectory moves by that much, far less than the fluid's own effect
    ours, bare = trajectory(model, 1000), trajectory(bare_model(mjcf.path("line")), 1000)
    moved = np.abs(trajectory(again, 1000) - ours).max()
    assert moved < 1e-3 * np.abs(bare - ours).max()
    # and the written text is a fixed point: compiled either way, the same model
    np.testing.assert_array_equal(
        trajectory(mujoco.MjSpec.from_string(xml).compile(), NSTEP), trajectory(again, NSTEP)
    )


def test_state_vector_round_trip_keeps_the_run() -> None:
    """mj_setState from a saved full-physics state continues exactly (what rollout relies on)."""
    model = MODELS["planar"]
    data = kick(model, mujoco.MjData(model))
    trajectory(model, 40, data)
    saved = state(model, data)
    ahead = trajectory(model, 60, data)
    restored = mujoco.MjData(model)
    mujoco.mj_setState(model, restored, saved, FULLPHYSICS)
    np.testing.assert_array_equal(trajectory(model, 60, restored), ahead)


@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")
def test_the_many_body_solve_continues_bit_for_bit_in_copies_and_after_reset() -> None:
    """Variant exact with three spheres (the many-body solve, started each step from its last
    solutions): a copy (copy.copy, copy.deepcopy, pickle, mj_copyData) continues the run bit
    for bit, also right after an mj_forward, and a reset
    mjData runs as a new one. The warm start travels with the copy and is dropped by
    mj_resetData; without that the runs differ in the last bits (1.5e-17 here), within the
    solve's tolerance."""
    xml = spring_spheres_xml(
        ((0.0, 0.0), (2.2, 0.0), (4.4, 0.3)), "exact", 1e-6, axes="xy", stiffness=3.0,
        timestep=2e-3,
    )  # fmt: skip
    model = mujoco.MjModel.from_xml_string(xml)
    assert hydro_plugin.check(model).degree > 0

    def started(data: mujoco.MjData) -> mujoco.MjData:
        data.qpos[:] = [0.05, 0.02, -0.04, 0.03, 0.02, -0.05]
        return data

    data = started(mujoco.MjData(model))
    trajectory(model, 30, data)
    for how in ("copy", "deepcopy", "pickle", "mj_copyData"):
        mujoco.mj_forward(model, data)
        continued = trajectory(model, 30, _copied(model, data, how))
        np.testing.assert_array_equal(continued, trajectory(model, 30, data), err_msg=how)
    fresh = trajectory(model, 30, started(mujoco.MjData(model)))
    mujoco.mj_resetData(model, data)
    np.testing.assert_array_equal(trajectory(model, 30, started(data)), fresh)
