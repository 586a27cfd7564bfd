"""The centre Jacobian J is kept per mjData while it is constant (spheres on translation-only
chains). An edit of a joint axis between steps, without mj_resetData (as a run over models that
differ in their axes does in mujoco.rollout or mujoco.batch), must still move the spheres along
the new axis: the run equals one whose J is computed afresh after the edit, on the dense,
fixed-W and sphere-space paths."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import kick, plugin_header, trajectory

import mjcf
from hydro_plugin.engine import instance as I
from mjcf import builder, fluid
from mjcf.swarm import swarm_spec


def _sphere_slide(model: mujoco.MjModel) -> int:
    """A slide joint that carries a fluid sphere's body from the world."""
    for j in range(model.njnt):
        body = model.jnt_bodyid[j]
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and model.body_parentid[body] == 0:
            return j
    raise AssertionError("no sphere slide")


def _edited_runs(model: mujoco.MjModel, axis: list[float]) -> tuple[np.ndarray, ...]:
    """(J kept across the edit, J recomputed after it, no edit): 100 steps after 50."""
    joint = _sphere_slide(model)
    original = model.jnt_axis[joint].copy()
    runs = []
    for edit, recompute in ((True, False), (True, True), (False, False)):
        model.jnt_axis[joint] = original
        data = kick(model, mujoco.MjData(model))
        trajectory(model, 50, data)
        if edit:
            model.jnt_axis[joint] = axis
        if recompute:  # what mj_resetData does
            plugin_header(data)[I.H_JREADY] = 0
            plugin_header(data)[I.H_JSREADY] = 0
        runs.append(trajectory(model, 100, data))
    model.jnt_axis[joint] = original
    return tuple(runs)


@pytest.mark.parametrize("integrator", ["EULER", "IMPLICITFAST"], ids=["fixed-W", "dense"])
def test_an_axis_edited_between_steps_is_followed(integrator: str) -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line")))
    model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    kept, fresh, unedited = _edited_runs(model, [0.8, 0.6, 0.0])
    scale = np.abs(fresh).max()
    assert np.abs(unedited - fresh).max() > 1e-3 * scale  # the edit matters
    np.testing.assert_allclose(kept, fresh, rtol=0, atol=1e-12 * scale)


def test_an_axis_edited_between_steps_is_followed_in_sphere_space() -> None:
    spec = swarm_spec(4)  # nv = 28 + 1: the sphere-space solve
    body = spec.worldbody.add_body(name="rail", pos=[0.0, -6.0, 0.0], mass=1.0,
                                   inertia=[0.4] * 3)  # fmt: skip
    body.add_joint(name="rail_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0], condim=1)
    fluid.tag_fluid_sphere(body)
    model = spec.compile()
    assert plugin_header(mujoco.MjData(model))[I.H_TREES] == 1
    kept, fresh, unedited = _edited_runs(model, [0.0, 0.6, 0.8])
    scale = np.abs(fresh).max()
    assert np.abs(unedited - fresh).max() > 1e-6 * scale
    np.testing.assert_allclose(kept, fresh, rtol=0, atol=1e-12 * scale)


def _without_ballast(n: int) -> mujoco.MjModel:
    """The swarm of n free spheres, without ballasts (so a sphere may leave its body's origin)."""
    return builder.remove_ballasts(swarm_spec(n)).compile()


@pytest.mark.parametrize("n", [2, 4], ids=["dense", "sphere-space"])
def test_a_free_sphere_moved_off_its_origin_between_steps_is_followed(n: int) -> None:
    """A free sphere whose centre is its body's origin has a constant centre Jacobian, decided
    at init. After an edit of geom_pos (with geom_sameframe, without which MuJoCo keeps the geom
    at the body frame) its centre turns with the body: the run must equal one whose mjData was
    made after the edit."""
    model = _without_ballast(n)
    geom, spin = model.body_geomadr[model.jnt_bodyid[0]], [3.0, -2.0, 1.0]
    runs = []
    for edit, remake in ((True, False), (True, True), (False, False)):
        model.geom_pos[geom], model.geom_sameframe[geom] = 0.0, 1
        data = kick(model, mujoco.MjData(model))
        data.qvel[3:6] = spin  # the first free joint's angular velocity
        trajectory(model, 20, data)
        if edit:
            model.geom_pos[geom], model.geom_sameframe[geom] = [0.3, 0.0, 0.0], 0
        if remake:  # a new mjData: its plugin instance sees the offset at init
            fresh = mujoco.MjData(model)
            fresh.time, fresh.qpos[:], fresh.qvel[:] = data.time, data.qpos, data.qvel
            fresh.act[:] = data.act
            data = fresh
        runs.append(trajectory(model, 100, data))
    kept, fresh, unedited = runs
    scale = np.abs(fresh).max()
    assert np.abs(unedited - fresh).max() > 1e-2 * scale  # the edit matters
    np.testing.assert_allclose(kept, fresh, rtol=0, atol=1e-12 * scale)
