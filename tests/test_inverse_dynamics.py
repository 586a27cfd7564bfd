"""Inverse dynamics with the fluid (hydro_plugin.state.inverse_dynamics).

Specification: the generalized force it returns for an acceleration q'' is the one under which
the fluid's equations of motion, (M + A_q) q'' = forces + G_q, give back q''. Checked by the
round trip through forward dynamics (RK4, where mj_forward's qacc is the continuous-time
acceleration), on slide, hinge and free joints, the paper's and the exact many-body variants, and
a wall. mujoco.mj_inverse alone does not satisfy it: it misses the fluid's inertia.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import mjcf
from hydro_plugin.state import inverse_dynamics
from mjcf.spring_spheres import spring_spheres_xml


def _walled_three() -> mujoco.MjModel:
    xml = spring_spheres_xml(((0, 0, 1.6), (2.6, 0.3, 2.0), (1.2, 2.5, 1.8)), "exact", 1e-6,
                             stiffness=3.0, integrator="RK4")  # fmt: skip
    xml = xml.replace(
        '<config key="tolerance"', '<config key="walls" value="floor"/><config key="tolerance"'
    ).replace(
        "<worldbody>",
        '<worldbody><geom name="floor" type="plane" size="20 20 1" contype="0" conaffinity="0"/>',
    )
    return mujoco.MjModel.from_xml_string(xml)


MODELS = {
    "line": lambda: mjcf.load("line"),
    "planar": lambda: mjcf.load("planar"),
    "swimmer3 (hinges, a free joint)": lambda: mjcf.load("swimmer3"),
    "exact, three spheres above a wall": _walled_three,
}


def _state(model: mujoco.MjModel, seed: int) -> tuple[mujoco.MjData, np.ndarray]:
    """A state with random velocities and controls, and a random acceleration."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    data.qvel[:] = rng.normal(scale=0.3, size=model.nv)
    data.ctrl[:] = rng.normal(scale=0.1, size=model.nu)
    return data, rng.normal(size=model.nv)


@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")
@pytest.mark.parametrize("name", list(MODELS))
def test_forward_dynamics_under_the_inverse_force_gives_back_the_acceleration(name) -> None:
    model = MODELS[name]()
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data, qacc = _state(model, seed=len(name))
    mujoco.mj_forward(model, data)
    actuator = data.qfrc_actuator.copy()  # (depends on the state and the controls only)
    data.qacc[:] = qacc
    force = inverse_dynamics(model, data)
    np.testing.assert_array_equal(data.qfrc_inverse, force)
    check = mujoco.MjData(model)
    check.qpos[:], check.qvel[:], check.ctrl[:] = data.qpos, data.qvel, data.ctrl
    check.qfrc_applied[:] = force - actuator
    mujoco.mj_forward(model, check)
    error = np.abs(check.qacc - qacc).max() / np.abs(qacc).max()
    assert error < 1e-9, error


def test_mj_inverse_alone_misses_the_fluids_inertia() -> None:
    """Why the function exists: mj_inverse's force for the same acceleration differs from it by
    A_q (q'' - q''*), q''* the forward acceleration (the plugin's force is a forward solve's)."""
    model = mjcf.load("line")
    data, qacc = _state(model, seed=0)
    data.qacc[:] = qacc
    mujoco.mj_inverse(model, data)
    alone = data.qfrc_inverse.copy()
    force = inverse_dynamics(model, data)
    assert np.abs(alone - force).max() > 1e-2 * np.abs(force).max()


def test_discrete_time_inverse_dynamics_is_refused() -> None:
    model = mjcf.load("line")
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_INVDISCRETE
    with pytest.raises(ValueError, match="mjENBL_INVDISCRETE"):
        inverse_dynamics(model, mujoco.MjData(model))


def test_an_inverse_without_the_passive_stage_is_refused() -> None:
    """With springs and dampers disabled MuJoCo skips the passive stage, so mj_inverse holds no
    fluid force to correct (the plugin's last one would be stale)."""
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # (an earlier evaluation that must not be taken)
    model.opt.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_SPRING | mujoco.mjtDisableBit.mjDSBL_DAMPER
    )
    with pytest.raises(ValueError, match="without the fluid's force evaluation"):
        inverse_dynamics(model, data)
