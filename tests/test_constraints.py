"""Constraints, limits and contacts act with the fluid's inertia; every integrator is exact.

The specification (issue 10): while equality constraints, joint limits or contacts act, one
``mj_step`` integrates accelerations with (M + A_q) q'' = f + G_q + J_c^T lambda, lambda being
MuJoCo's own constraint force; and the integrated acceleration is the one the integrator's matrix
W (M for RK4, M + h B for Euler, M - h D for the implicit ones) gives for the coupled system.
The fluid's A_q and G_q come from :mod:`hydro_plugin.state` (the kernel), f is every other smooth
force; MuJoCo's qacc, qfrc_constraint and efc_* are read after ``mj_forward``.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np
import pytest

import hydro_plugin
from hydro_plugin.state import generalized_terms, linear_momentum
from mjcf import builder

RK4, EULER = mujoco.mjtIntegrator.mjINT_RK4, mujoco.mjtIntegrator.mjINT_EULER
IMPLICITFAST = mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def rod_spec(rod: bool = True, integrator: int = RK4, h: float = 5e-4) -> mujoco.MjSpec:
    """Spheres R = 2 and 1 (shells 1), both internal masses driven, optionally a rigid rod
    (a fixed tendon x2 - x1 held by a tendon equality)."""
    spec = builder.build_spec(builder.line(R=(2.0, 1.0), m=(1.0, 1.0), x0=(-4.0, 2.0)))
    spec.option.integrator = integrator
    spec.option.timestep = h
    if rod:
        builder.add_rod(spec, "x1", "x2")
    return spec


def drive(model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
    data.ctrl[:] = [0.6 * np.cos(2.0 * t), 0.4 * np.cos(2.0 * t - 2.9)][: model.nu]


def momentum_drift(model: mujoco.MjModel, seconds: float) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    p0 = linear_momentum(model, data)[0]
    worst = 0.0
    for _ in range(int(round(seconds / model.opt.timestep))):
        drive(model, data, data.time)
        mujoco.mj_step(model, data)
        worst = max(worst, abs(linear_momentum(model, data)[0] - p0))
    return worst


def smooth_force(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """f: every smooth force but the fluid's (what MuJoCo sums, less qfrc_fluid)."""
    return data.qfrc_smooth - data.qfrc_fluid


@pytest.mark.parametrize("integrator", [RK4, EULER])
def test_an_active_equality_constraint_sees_the_fluid_inertia(integrator: int) -> None:
    model = rod_spec(integrator=integrator).compile()
    data = mujoco.MjData(model)
    data.qvel[:] = [0.3, 0.5, 0.2, -0.4]
    drive(model, data, 0.0)
    mujoco.mj_forward(model, data)
    assert data.nefc >= 1
    A_q, G_q = generalized_terms(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    lhs = (M + A_q) @ data.qacc
    rhs = smooth_force(model, data) + G_q + data.qfrc_constraint
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * np.abs(rhs).max())
    # and the rod holds: x1'' = x2'' to the softness of the constraint
    assert abs(data.qacc[2] - data.qacc[0]) < 1e-3 * np.abs(data.qacc).max()


@pytest.mark.slow  # 7 s; tests/test_mechanism_scenarios.py checks the rod scenario by default
def test_a_rigid_rod_between_unequal_spheres_conserves_momentum() -> None:
    """Issue 10 (a): no larger drift than the same pair without the rod (RK4, 4 s)."""
    free = momentum_drift(rod_spec(rod=False).compile(), 4.0)
    rod = momentum_drift(rod_spec(rod=True).compile(), 4.0)
    assert rod <= max(free, 1e-9), (rod, free)


def test_a_compliant_mass_on_its_joint_limit_conserves_momentum() -> None:
    """Issue 10 (e): the compliant mass hits its range; drift no larger than without range."""
    drifts = {}
    for limited in (True, False):
        spec = builder.build_spec(builder.line_compliant())
        spec.option.integrator = RK4
        spec.joint("xi2").range = [-0.3, 0.3] if limited else [-1.7, 1.7]
        model = spec.compile()
        data = mujoco.MjData(model)
        data.qvel[3] = 2.0  # throws the compliant mass against its stop
        mujoco.mj_forward(model, data)
        p0 = linear_momentum(model, data)[0]
        hits, worst = 0, 0.0
        for _ in range(4000):
            drive(model, data, data.time)
            mujoco.mj_step(model, data)
            hits += data.nefc > 0
            worst = max(worst, abs(linear_momentum(model, data)[0] - p0))
        drifts[limited] = (worst, hits)
    assert drifts[True][1] > 0 and drifts[False][1] == 0  # the stop acted, and only there
    assert drifts[True][0] <= max(drifts[False][0], 1e-9), drifts


@pytest.mark.parametrize(
    "integrator",
    [IMPLICITFAST, pytest.param(mujoco.mjtIntegrator.mjINT_IMPLICIT, marks=pytest.mark.slow)],
)
def test_implicit_integrators_conserve_momentum_like_euler(integrator: int) -> None:
    """The implicit integrators fold the servo's velocity derivative into W; the coupled solve
    uses the same W, so momentum drifts no more than under Euler (which has no such term)."""
    drifts = {}
    for which in (EULER, integrator):
        drifts[which] = momentum_drift(rod_spec(rod=False, integrator=which).compile(), 2.0)
    assert drifts[integrator] <= 1.01 * drifts[EULER] + 1e-12, drifts


def test_unsupported_constraint_settings_are_refused_naming_the_option() -> None:
    spec = rod_spec()
    spec.option.noslip_iterations = 3
    with pytest.raises(ValueError, match="noslip"):
        spec.compile()  # MuJoCo's compiler steps the model once: the rod is active
    model = rod_spec().compile()
    model.opt.noslip_iterations = 3
    with pytest.raises(hydro_plugin.DeclarationError, match="noslip"):
        hydro_plugin.check(model)
    model.opt.noslip_iterations = 3
    data = mujoco.MjData(model)
    with pytest.raises(mujoco.FatalError, match="noslip"):
        mujoco.mj_step(model, data)


def test_the_fixed_point_alternative_contracts_only_with_the_ballast() -> None:
    """The design considered first (issue 10): iterate MuJoCo's constrained solve with M and the
    fluid force from its qacc. Its iteration matrix is A_q P M^-1 (P the constraint projection).
    With the ballast, A_q holds only A(P) and the iteration contracts; without it A_q holds A_0
    too and it diverges. (The plugin's Newton solve needs neither.)"""
    radius = {}
    for ballast in (True, False):
        spec = rod_spec()
        if not ballast:
            for body in list(spec.bodies):
                if body.name.endswith("_added_mass"):
                    spec.delete(body)
        model = spec.compile()
        data = mujoco.MjData(model)
        data.qvel[:] = [0.3, 0.5, 0.2, -0.4]
        drive(model, data, 0.0)
        mujoco.mj_forward(model, data)
        A_q, _ = generalized_terms(model, data)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        Jc = data.efc_J.reshape(data.nefc, model.nv)
        Minv = np.linalg.inv(M)
        P = np.eye(model.nv) - Minv @ Jc.T @ np.linalg.solve(Jc @ Minv @ Jc.T, Jc)
        radius[ballast] = max(abs(np.linalg.eigvals(A_q @ P @ Minv)))
    print(f"fixed-point contraction: {radius[True]:.3g} with ballast, {radius[False]:.3g} without")
    assert radius[True] < 0.1 and radius[False] > 1.0


@pytest.mark.parametrize("integrator", [RK4, EULER, IMPLICITFAST])
def test_constrained_steps_are_the_same_in_every_stepping_path(integrator: int) -> None:
    """mj_step, mj_step1/ctrl/mj_step2 (dm_control's legacy stepping), threaded rollout and
    mujoco.batch give the same trajectory, bit for bit, while the rod acts. One exception: an
    RK4 model stepped by mj_step2 is redone with mj_step inside the step, after which MuJoCo
    copies qacc (the first stage's) into the constraint solver's warm start, where mj_step leaves
    the last stage's; the next step's solve then starts elsewhere and agrees to its tolerance."""
    from helpers import controls, kick, trajectory

    model = rod_spec(integrator=integrator).compile()
    nstep = 60
    reference = trajectory(model, nstep)
    u = controls(model, nstep)
    data = kick(model, mujoco.MjData(model))
    for k in range(nstep):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = u[k]
        mujoco.mj_step2(model, data)
    if integrator == RK4:
        np.testing.assert_allclose(np.r_[data.qpos, data.qvel], reference[-1, 1:], rtol=1e-10)
    else:
        np.testing.assert_array_equal(np.r_[data.qpos, data.qvel], reference[-1, 1:])
    b = mujoco.batch.Batch(model, 2, nthread=2)
    b.qvel[:] = kick(model, mujoco.MjData(model)).qvel
    for k in range(nstep):
        b.ctrl[:] = u[k]
        b.step()
    for sim in range(2):
        np.testing.assert_array_equal(np.r_[b.qpos[sim], b.qvel[sim]], reference[-1, 1:])
    start = kick(model, mujoco.MjData(model))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, start, initial, spec)
    states, _ = mujoco.rollout.rollout(
        model, [mujoco.MjData(model) for _ in range(2)], np.tile(initial, (3, 1)),
        np.tile(u, (3, 1, 1)),
    )  # fmt: skip
    for sim in range(3):
        np.testing.assert_array_equal(states[sim, -1, 1 : 1 + model.nq], reference[-1, 1:5])
