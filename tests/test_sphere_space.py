"""The sphere-space solve over kinematic trees (engine/sphere_space.py) is the dense coupled
solve in other arithmetic: for every integrator, the fluid force it returns equals the one the
dense nv x nv solve returns for the same model and state (the dense path is the one checked
against MuJoCo's own matrices in tests/test_fluid_forces.py and tests/test_constraints.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import plugin_header as header

from hydro_plugin.engine import instance as I
from hydro_plugin.engine import sphere_system as system
from mjcf import fluid
from mjcf.swarm import swarm_spec


@pytest.mark.parametrize(
    ("integrator", "damping"),
    [("EULER", 0.0), ("EULER", 0.7), ("RK4", 0.0), ("IMPLICITFAST", 0.7), ("IMPLICIT", 0.7)],
)
def test_sphere_space_force_is_the_dense_solve(integrator: str, damping: float) -> None:
    """Joint damping makes Euler's W = M + h diag(B) differ from M, and enters D."""
    spec = swarm_spec(8)  # 8 free spheres with servo-driven internal masses: nv = 56
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    model = spec.compile()
    model.dof_damping[:] = damping
    assert_as_dense(model, 0.4)


@pytest.mark.parametrize(
    ("count", "integrator"), [(17, "EULER"), (17, "IMPLICITFAST"), (9, "IMPLICIT")]
)
def test_krylov_solve_of_a_larger_swarm_is_the_dense_solve(count: int, integrator: str) -> None:
    """Sphere systems too large for the direct solves, solved by preconditioned GMRES: 17
    spheres (beyond the inertia form), and 9 with implicit, whose S is not symmetric (beyond the
    LU of I + A S; the eight-sphere cases above take the inertia form, or that LU)."""
    assert 3 * 8 <= system.DIRECT_MAX < 3 * 9 and system.INERTIA_FORM_MAX < 3 * 17
    spec = swarm_spec(count)
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    model = spec.compile()
    model.dof_damping[:] = 0.7
    assert_as_dense(model, 0.4)


@pytest.mark.parametrize("fixed", [True, False], ids=["with a fixed sphere", "all moving"])
def test_trees_of_several_spheres_and_spheres_fixed_to_the_world(fixed: bool) -> None:
    """A tree holding two spheres (one on a hinge under a free sphere, off its body's origin: a
    rotating chain, so J and J' q' are evaluated each time, and an S block coupling the two)
    and a sphere welded to the world (in no tree, so S is singular: the LU of I + A S) give the
    dense solve's force too; without the welded sphere, the inertia form does."""
    spec = swarm_spec(6)
    arm = spec.body("sphere0").add_body(
        name="arm", pos=[0.0, 0.0, 1.6], mass=0.5, inertia=[0.05] * 3
    )
    arm.add_joint(name="swing", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], damping=0.3)
    arm.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.5, 0, 0], pos=[1.0, 0, 0], condim=1)
    fluid.tag_fluid_sphere(arm)
    if fixed:
        rock = spec.worldbody.add_body(name="rock", pos=[-3.0, 0.0, 0.0])
        rock.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.8, 0, 0], condim=1)
        fluid.tag_fluid_sphere(rock)
    assert_as_dense(spec.compile(), 0.1)


@pytest.mark.parametrize("integrator", ["EULER", "RK4"])
@pytest.mark.parametrize("joints", [("slide",), ("slide", "slide"), ("hinge",)])
def test_a_sphere_with_fewer_than_three_freedoms_in_its_own_tree(
    joints: tuple[str, ...], integrator: str
) -> None:
    """A sphere on one or two slides, or swinging on a hinge, in a tree of its own beside free
    spheres: its S block has rank 1 or 2 (singular), so the inertia form, which inverts it, must
    not be taken. Whether the closed-form inverse refuses the block or the residual check then
    rejects the result, the solve goes on to the LU and gives the dense solve's force."""
    spec = swarm_spec(7)
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    rail = spec.worldbody.add_body(name="rail", pos=[-3.5, 0, 0], mass=1.0, inertia=[0.4] * 3)
    for k, kind in enumerate(joints):
        rail.add_joint(
            name=f"{kind}{k}", type=getattr(mujoco.mjtJoint, f"mjJNT_{kind.upper()}"),
            axis=[1, k, 0], pos=[0, 0, 1.5] if kind == "hinge" else [0, 0, 0],
        )  # fmt: skip
    rail.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1, 0, 0], condim=1)
    fluid.tag_fluid_sphere(rail)
    assert_as_dense(spec.compile(), 0.2)


def assert_as_dense(model: mujoco.MjModel, spread: float) -> None:
    """qfrc_fluid of the sphere-space solve and of the dense one, at random separated states."""
    data = mujoco.MjData(model)
    h = header(data)
    assert h[I.H_TREES] == 1 and h[I.H_TREES_IMPLICIT] == 1  # no tendon couples two trees
    rng = np.random.default_rng(3)
    for _ in range(3):
        mujoco.mj_resetData(model, data)
        data.qpos[:] += rng.uniform(-spread, spread, model.nq)  # MuJoCo renormalises quaternions
        data.qvel[:] = rng.normal(size=model.nv)
        data.ctrl[:] = rng.normal(scale=0.3, size=model.nu)
        data.qfrc_applied[:] = rng.normal(size=model.nv)
        mujoco.mj_forward(model, data)
        assert data.nefc == 0
        spaced = data.qfrc_fluid.copy()
        h[I.H_TREES] = 0  # the same evaluation through the dense solve
        mujoco.mj_forward(model, data)
        h[I.H_TREES] = 1
        dense = data.qfrc_fluid.copy()
        assert np.abs(dense).max() > 1e-3  # the fluid is doing something
        np.testing.assert_allclose(spaced, dense, rtol=1e-10, atol=1e-11 * np.abs(dense).max())
