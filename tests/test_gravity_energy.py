"""Gravity's potential in hydro_plugin.state.total_energy: the energy the model conserves.

Specifications: a released mechanism under gravity (a hinge pendulum whose bob is a fluid sphere,
beside a sphere on sprung slides) keeps T (bodies and fluid) + V_spring + V_gravity constant to
RK4's accuracy while gravity moves energy in and out of T + V_spring; the gravity part is
MuJoCo's own potential (mjENBL_ENERGY); the fluid's inertia has no weight, so a ballast (which
MuJoCo would weigh) is refused unless gravcomp = 1 cancels its weight, and then the motion is
that of the same spheres without a ballast.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from comparisons.mechanism import examples
from hydro_plugin import state
from mjcf import builder
from mjcf.fluid import declare_fluid

GRAVITY = (0.0, -9.81, 0.0)


def _pendulum() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = examples.pendulum_and_sphere(gravity=GRAVITY, k_y=30.0, variant="lamb")
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = 1e-3
    data = mujoco.MjData(model)
    data.qpos[:] = [0.6, 4.2, 3.4]  # swing, bx, by (the ball at its start, the arm swung)
    data.qvel[:] = [-0.2, 0.0, 0.0]
    return model, data


def test_a_released_pendulum_under_gravity_conserves_the_total_energy() -> None:
    model, data = _pendulum()
    E, V_g, kinetic = [], [], []
    for step in range(2001):  # 2 s
        if step % 20 == 0:
            E.append(state.total_energy(model, data))
            V_g.append(state.gravity_energy(model, data))
            kinetic.append(state.kinetic_energy(model, data))
        mujoco.mj_step(model, data)
    E, V_g, scale = np.array(E), np.array(V_g), max(kinetic)
    drift = np.abs(E - E[0]).max() / scale
    print(f"gravity pendulum: V_g range {np.ptp(V_g) / scale:.3g}, drift {drift:.3g} of max T")
    assert np.ptp(V_g) > 0.5 * scale  # gravity does work: without V_g, E would not be constant
    assert drift <= 1e-10


def test_gravity_energy_is_mujocos_potential_of_the_bodies() -> None:
    model, data = _pendulum()
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    rng = np.random.default_rng(7)
    for _ in range(3):
        data.qpos[:] = [rng.uniform(-1, 1), 4.2 + rng.uniform(-1, 1), 3.4 + rng.uniform(-1, 1)]
        mujoco.mj_forward(model, data)
        potential = state.gravity_energy(model, data) + state.spring_energy(model, data)
        assert abs(state.gravity_energy(model, data)) > 1.0
        assert potential == pytest.approx(data.energy[0], rel=1e-12, abs=1e-12)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    assert state.gravity_energy(model, data) == 0.0


def _falling_pair(ballast: str) -> mujoco.MjModel:
    """Two spheres under gravity -y: ``s1`` on a y slide, ``s2`` on x and y slides; `ballast`:
    ``"weighed"`` (gravcomp 0), ``"cancelled"`` (gravcomp 1, the builder's) or ``"none"``."""
    spec = mujoco.MjSpec()
    spec.option.gravity = list(GRAVITY)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    declare_fluid(spec, 1.0, "paper")
    builder.add_fluid_sphere(spec, "s1", 1.0, (0.0, 0.0), 0.5, axes=("y",))
    builder.add_fluid_sphere(spec, "s2", 1.5, (4.0, 1.0), 2.0, axes=("x", "y"))
    for name in ("s1", "s2"):
        body = spec.body(f"{name}_added_mass")
        if ballast == "none":
            spec.delete(body)
        elif ballast == "weighed":
            body.gravcomp = 0.0
    return spec.compile()


def test_a_weighed_ballast_is_refused_and_a_cancelled_one_changes_nothing() -> None:
    with pytest.raises(ValueError, match="fluid ballast 's1_added_mass'.*gravcomp"):
        _falling_pair("weighed")  # refused when MuJoCo compiles it (its forward pass)
    runs = {}
    for ballast in ("cancelled", "none"):
        model = _falling_pair(ballast)
        data = mujoco.MjData(model)
        data.qvel[:] = [0.3, -0.2, 0.5]
        E0, V0 = state.total_energy(model, data), state.gravity_energy(model, data)
        for _ in range(1000):  # 1 s: s1 falls about 0.65, s2 about 0.6
            mujoco.mj_step(model, data)
        assert state.gravity_energy(model, data) - V0 < -5.0  # they fell
        assert state.total_energy(model, data) == pytest.approx(E0, rel=1e-9, abs=1e-9)
        runs[ballast] = data.qpos.copy()
    np.testing.assert_allclose(runs["cancelled"], runs["none"], rtol=1e-9, atol=1e-9)
    # MuJoCo skips gravcomp when springs and dampers are both off: the ballast weighs again
    cancelled = _falling_pair("cancelled")
    off = int(mujoco.mjtDisableBit.mjDSBL_SPRING) | int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
    cancelled.opt.disableflags |= off
    with pytest.raises(ValueError, match="fluid ballast"):
        state.gravity_energy(cancelled, mujoco.MjData(cancelled))


def test_no_buoyancy_a_lone_sphere_falls_at_m_over_m_plus_added_mass() -> None:
    """What the energy states about the physics, as motion: gravity weighs the shell alone and
    the fluid only adds inertia, so a lone sphere (shell m) accelerates at g m / (m + A_0)."""
    model = _falling_pair("none")
    data = mujoco.MjData(model)
    data.qpos[:] = [0.0, 4.0 + 1e3, 1.0]  # s2 far away: s1 alone
    mujoco.mj_forward(model, data)
    m, A0 = 0.5, 2.0 / 3.0 * math.pi
    assert data.qacc[0] == pytest.approx(GRAVITY[1] * m / (m + A0), rel=1e-6)


def test_gravcomp_set_at_run_time_without_compiled_gravcomp_is_mujocos_none() -> None:
    """MuJoCo compiles a count of gravity-compensated bodies (ngravcomp) and applies none when
    it is zero, whatever body_gravcomp says later: the energy then weighs every body fully
    (conserved as the run is) and warns that the buoyancy asked for is not applied; mj_setConst
    recounts, and both agree again with the compensation applied."""
    model = _falling_pair("none")
    assert model.ngravcomp == 0
    sphere = int(np.flatnonzero(model.body_geomnum)[-1])
    model.body_gravcomp[sphere] = 0.5
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with pytest.warns(RuntimeWarning, match="compiled without gravity compensation"):
        E0 = state.total_energy(model, data)
    for _ in range(300):
        mujoco.mj_step(model, data)
    with pytest.warns(RuntimeWarning, match="ngravcomp = 0"):
        assert state.total_energy(model, data) == pytest.approx(E0, rel=1e-9, abs=1e-9)
    mujoco.mj_setConst(model, mujoco.MjData(model))  # (it uses an mjData as scratch)
    assert model.ngravcomp == 1
    mujoco.mj_forward(model, data)
    E1 = state.total_energy(model, data)
    for _ in range(300):
        mujoco.mj_step(model, data)
    assert state.total_energy(model, data) == pytest.approx(E1, rel=1e-9, abs=1e-9)
