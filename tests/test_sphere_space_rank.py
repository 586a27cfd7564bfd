"""The sphere-space solve stays the dense solve where S = J W^-1 J^T is singular or not
symmetric: spheres whose centres cannot move in all three directions (a sphere on a ball joint,
off its pivot, moves on a sphere about it: S has rank 2, so the inertia form
(S^-1 + A) v = S^-1 u does not exist, and round-off can let its factorization succeed), and
free bodies of anisotropic inertia under implicitfast, whose W carries MuJoCo's non-symmetric
gyroscopic derivative (with the sphere off the body's origin, S is not symmetric).
(Found in review of the inertia form.)"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import plugin_header as header

from hydro_plugin.engine import instance as I
from mjcf import fluid

AXES = np.eye(3)


def pendulum_spheres(count: int, integrator: str) -> mujoco.MjModel:
    """`count` spheres (R = 1), each on a ball joint whose pivot is off the centre, each with an
    internal mass on three slides and three hinges (nv = 9 per tree: sphere space applies)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 1e-3
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    fluid.declare_fluid(spec, 1.0)
    offset = [0.9, 0.2, -0.3]
    for k in range(count):
        body = spec.worldbody.add_body(
            name=f"pendulum{k}", pos=[3.5 * k, 0, 0], mass=1.0, ipos=offset,
            inertia=[0.1] * 3, explicitinertial=True,
        )  # fmt: skip
        body.add_joint(name=f"pivot{k}", type=mujoco.mjtJoint.mjJNT_BALL, damping=0.2)
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0], pos=offset, contype=0,
            conaffinity=0,
        )  # fmt: skip
        fluid.tag_fluid_sphere(body)
        inner = body.add_body(name=f"mass{k}", pos=offset, mass=0.5, inertia=[0.01] * 3)
        for a, axis in enumerate(AXES):
            inner.add_joint(name=f"x{k}{a}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
            inner.add_joint(name=f"r{k}{a}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis)
    return spec.compile()


def spinning_tops(count: int, integrator: str) -> mujoco.MjModel:
    """`count` free bodies of anisotropic inertia, each with its sphere off the body origin."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = 1e-2
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    fluid.declare_fluid(spec, 1.0)
    for k in range(count):
        body = spec.worldbody.add_body(
            name=f"top{k}", pos=[3.5 * k, 0, 0], mass=1.0, ipos=[0, 0, 0],
            inertia=[0.3, 0.5, 0.7], explicitinertial=True,
        )  # fmt: skip
        body.add_freejoint(name=f"free{k}")
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0], pos=[0.5, 0.2, -0.1],
            contype=0, conaffinity=0,
        )  # fmt: skip
        fluid.tag_fluid_sphere(body)
    return spec.compile()


@pytest.mark.parametrize("integrator", ["EULER", "RK4", "IMPLICITFAST", "IMPLICIT"])
def test_spheres_on_ball_joints_get_the_dense_force(integrator: str) -> None:
    assert_as_dense(pendulum_spheres(3, integrator), 1.0)


@pytest.mark.parametrize("integrator", ["IMPLICITFAST", "IMPLICIT"])
def test_anisotropic_free_bodies_get_the_dense_force(integrator: str) -> None:
    assert_as_dense(spinning_tops(4, integrator), 3.0)


def assert_as_dense(model: mujoco.MjModel, speed: float) -> None:
    """qfrc_fluid of the sphere-space solve and of the dense one at 60 random states."""
    data = mujoco.MjData(model)
    h = header(data)
    assert h[I.H_TREES] == 1
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(60):
        mujoco.mj_resetData(model, data)
        data.qpos[:] += rng.uniform(-0.5, 0.5, model.nq)
        data.qvel[:] = rng.normal(scale=speed, size=model.nv)
        data.qfrc_applied[:] = rng.normal(size=model.nv)
        mujoco.mj_forward(model, data)
        spaced = data.qfrc_fluid.copy()
        h[I.H_TREES] = 0  # the same evaluation through the dense solve
        mujoco.mj_forward(model, data)
        h[I.H_TREES] = 1
        dense = data.qfrc_fluid.copy()
        assert np.abs(dense).max() > 1e-3
        worst = max(worst, np.abs(spaced - dense).max() / np.abs(dense).max())
    assert worst < 1e-10, f"sphere-space force differs from the dense one by {worst:.3g} (relative)"
