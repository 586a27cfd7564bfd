"""Small helpers shared by the plugin tests: reference trajectories and models without the fluid.

A trajectory here is the (nstep, 1 + nq + nv) array of [time, qpos, qvel] after each step of
``mj_step`` from a kicked start, with the servo targets changed every step.
"""

from __future__ import annotations

import ctypes
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from mjcf import schema

FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS


def close_triple(gap: float, shape: str) -> np.ndarray:
    """Spheres 0 and 1 (unit radius) at surface gap `gap`; sphere 2 on their line 2.5 R beyond
    sphere 1 ("line"), or off it near the gap ("off-line"): centres (3, 3)."""
    d = 2.0 + gap
    third = [d + 2.5, 0.0, 0.0] if shape == "line" else [d / 2, 2.3, 0.4]
    return np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0], third])


def plugin_header(data: mujoco.MjData) -> np.ndarray:
    """The plugin instance buffer's header words of `data` (one fluid instance), writable."""
    from hydro_plugin.engine import instance

    words = ctypes.c_int64 * instance.H_SIZE
    return np.ctypeslib.as_array(words.from_address(int(data.plugin_data[0])))


def controls(model: mujoco.MjModel, nstep: int) -> np.ndarray:
    """Servo targets (nstep, nu) that move every commanded mass and change every step."""
    k = np.arange(nstep)[:, None]
    return 0.8 * np.sin(0.02 * k + np.arange(model.nu)[None, :])


def kick(model: mujoco.MjModel | None, data: mujoco.MjData) -> mujoco.MjData:
    """Give every dof a distinct velocity (spheres approach, masses move)."""
    data.qvel[:] = np.linspace(0.4, -0.5, data.qvel.size)
    return data


def state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    out = np.zeros(mujoco.mj_stateSize(model, FULLPHYSICS))
    mujoco.mj_getState(model, data, out, FULLPHYSICS)
    return out


def row(data: mujoco.MjData) -> np.ndarray:
    return np.concatenate([[data.time], data.qpos, data.qvel])


def trajectory(model: mujoco.MjModel, nstep: int, data: mujoco.MjData | None = None) -> np.ndarray:
    """mj_step `nstep` times from `data` (default: a kicked fresh MjData), ctrl set each step."""
    data = data if data is not None else kick(model, mujoco.MjData(model))
    u = controls(model, nstep)
    out = np.empty((nstep, 1 + model.nq + model.nv))
    for k in range(nstep):
        data.ctrl[:] = u[k]
        mujoco.mj_step(model, data)
        out[k] = row(data)
    return out


def without_fluid(xml: str) -> str:
    """The MJCF text with the fluid plugin's instance and body tags removed (same bodies)."""
    root = ET.fromstring(xml)
    for extension in root.iter("extension"):
        for plugin in list(extension):
            if plugin.get("plugin") == schema.PLUGIN_NAME:
                extension.remove(plugin)
    for body in root.iter("body"):
        for tag in list(body.findall("plugin")):
            body.remove(tag)
    return ET.tostring(root, encoding="unicode")


def bare_model(path: Path | str) -> mujoco.MjModel:
    """The model of MJCF file `path` without the fluid."""
    return mujoco.MjModel.from_xml_string(without_fluid(Path(path).read_text()))


def assert_coupled_acceleration(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
    """At random states (RK4, so MuJoCo integrates with its M alone): the acceleration MuJoCo
    integrates after mj_forward solves (M + A_q) q'' = f + G_q with the A_q, G_q of the Python
    API (f: every other smooth force), and qfrc_fluid is G_q - A_q q''."""
    from hydro_plugin.state import generalized_terms

    rng = np.random.default_rng(seed)
    for _ in range(2):
        data.qpos[:] = rng.uniform(-0.2, 0.2, model.nv)
        data.qvel[:] = rng.normal(size=model.nv)
        data.qfrc_applied[:] = rng.normal(size=model.nv)
        mujoco.mj_forward(model, data)
        A_q, G_q = generalized_terms(model, data)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        expected = np.linalg.solve(M + A_q, data.qfrc_smooth - data.qfrc_fluid + G_q)
        applied = np.linalg.solve(M, data.qfrc_smooth)
        np.testing.assert_allclose(
            applied, expected, rtol=1e-9, atol=1e-11 * np.abs(expected).max()
        )
        tau = G_q - A_q @ expected
        np.testing.assert_allclose(
            data.qfrc_fluid, tau, rtol=1e-9, atol=1e-11 * np.abs(tau).max()
        )
        assert np.abs(G_q).max() > 1e-3  # the velocity terms are doing something


def energy_drift(model: mujoco.MjModel, data: mujoco.MjData, steps: int = 200) -> float:
    """Largest |E - E0| / E0 of the total energy (hydro_plugin.state.total_energy) over `steps`
    mj_steps from data's state, sampled every tenth step; asserts that the run moved."""
    from hydro_plugin.state import total_energy

    mujoco.mj_forward(model, data)
    e0, worst = total_energy(model, data), 0.0
    for step in range(steps):
        mujoco.mj_step(model, data)
        if step % 10 == 9:
            worst = max(worst, abs(total_energy(model, data) - e0))
    assert np.abs(data.qvel).max() > 0.1  # it moved
    return worst / e0


def plain_python_errors(code: str) -> tuple[float, float]:
    """Run `code` with NUMBA_DISABLE_JIT=1 (tests/test_jit_disabled.py's rule) in a fresh
    process from the repository root; the two numbers it prints last (the errors of A and g of
    a small case). Skips when this process already runs without the JIT."""
    import os
    import subprocess
    import sys

    import pytest

    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        pytest.skip("already running without the JIT")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    err_A, err_g = (float(x) for x in proc.stdout.split()[-2:])
    return err_A, err_g
