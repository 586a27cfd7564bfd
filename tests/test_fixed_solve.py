"""The fixed-W solve (engine/fixed_solve.py) is the dense coupled solve, computed another way.

On slide-only models under Euler or RK4 the plugin solves through J's nonzero rows with Q and T
built once from the integrator's matrix W. Specified here: it gives the dense solve's trajectory
to round-off, it is built once while W stays the same, and an edit of what W is made of (masses,
damping, timestep) or a reset rebuilds it, so the physics follows the edit.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import kick, plugin_header, trajectory

import mjcf
from hydro_plugin.engine import instance as I
from mjcf.fluid import tag_fluid_sphere


def _run(model: mujoco.MjModel, nstep: int, dense: bool, data: mujoco.MjData | None = None):
    """Rows [time, qpos, qvel] of `nstep` steps with changing controls, by the fixed-W solve or
    (dense) by the dense one; and the number of fixed-W builds."""
    data = data if data is not None else kick(model, mujoco.MjData(model))
    header = plugin_header(data)
    if dense:
        header[I.H_WFIXED] = 0
    return trajectory(model, nstep, data), int(header[I.H_WBUILDS])


@pytest.mark.parametrize("name", mjcf.MODEL_NAMES)
@pytest.mark.parametrize("integrator", ["EULER", "RK4"])
def test_the_fixed_solve_is_the_dense_solve(name: str, integrator: str) -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.path(name)))
    model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    model.dof_damping[:] = 0.3  # Euler's W then carries h diag(B)
    header = plugin_header(mujoco.MjData(model))
    assert header[I.H_WFIXED] == 1, "the shipped models are slide-only"
    data = kick(model, mujoco.MjData(model))
    fixed, builds = _run(model, 400, dense=False, data=data)
    assert plugin_header(data)[I.H_WK] > 0, "the build kept the fixed solve"
    dense, none = _run(model, 400, dense=True)
    assert builds == 1 and none == 0
    scale = np.abs(dense).max()
    assert np.abs(fixed - dense).max() <= 1e-12 * scale


def test_an_edit_of_w_rebuilds_and_the_physics_follows_it() -> None:
    """Masses, damping and the timestep edited between steps: the run equals the dense solve's,
    which forms W afresh at every evaluation, and each edit rebuilds Q and T once."""
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line_compliant")))
    runs = {}
    for dense in (False, True):
        m = mujoco.MjModel.from_xml_path(str(mjcf.path("line_compliant")))
        data = kick(m, mujoco.MjData(m))
        parts = [_run(m, 100, dense, data)[0]]
        m.body_mass[1] *= 1.5
        parts.append(_run(m, 100, dense, data)[0])
        m.dof_damping[:] = 0.8
        parts.append(_run(m, 100, dense, data)[0])
        m.opt.timestep *= 0.5
        out, builds = _run(m, 100, dense, data)
        runs[dense] = (np.concatenate(parts + [out]), builds)
    (fixed, builds), (dense, _) = runs[False], runs[True]
    assert builds == 4
    np.testing.assert_allclose(fixed, dense, rtol=0, atol=1e-12 * np.abs(dense).max())
    # and the edits change the physics (the comparison above is not between equal runs)
    unedited, _ = _run(model, 400, dense=False)
    assert np.abs(unedited[-1] - fixed[-1]).max() > 1e-3


def test_a_reset_rebuilds() -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line")))
    data = kick(model, mujoco.MjData(model))
    first, builds = _run(model, 50, dense=False, data=data)
    assert builds == 1
    mujoco.mj_resetData(model, data)
    again, builds = _run(model, 50, dense=False, data=kick(model, data))
    assert builds == 2
    np.testing.assert_array_equal(first, again)


def test_contacts_take_the_constrained_solve() -> None:
    """With constraint rows the fixed-W solve does not apply (the constrained one does)."""
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line")))
    model.jnt_limited[:] = 1
    model.jnt_range[:] = [-0.01, 0.01]  # every joint at a limit from the first step
    data = mujoco.MjData(model)
    _, builds = _run(model, 20, dense=False, data=data)
    assert data.nefc > 0 and builds == 0


def test_dependent_rows_of_j_are_left_to_the_dense_solve() -> None:
    """A sphere on a diagonal slide moves two centre coordinates together: J's nonzero rows are
    linearly dependent and S is singular, so T = S^-1 does not exist; that model takes the dense
    solve, with the same motion."""
    spec = mujoco.MjSpec.from_file(str(mjcf.path("line")))
    for joint in spec.joints:
        if joint.type == mujoco.mjtJoint.mjJNT_SLIDE and joint.parent.parent.name == "world":
            joint.axis = [1.0, 1.0, 0.0]
            break
    model = spec.compile()
    header = plugin_header(mujoco.MjData(model))
    assert header[I.H_WFIXED] == 1
    fixed, _ = _run(model, 300, dense=False)
    dense, _ = _run(model, 300, dense=True)
    data = mujoco.MjData(model)
    _run(model, 1, dense=False, data=data)
    assert plugin_header(data)[I.H_WK] == 0  # (3 rows: x, y of the tilted sphere, x of the other)
    np.testing.assert_allclose(fixed, dense, rtol=0, atol=1e-12 * np.abs(dense).max())


def test_a_failed_build_keeps_nothing() -> None:
    """A W that is not positive definite fails every evaluation, as the dense solve does: the
    Q and T of the last good W are not used again."""
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line")))
    data = kick(model, mujoco.MjData(model))
    _run(model, 5, dense=False, data=data)
    inner = next(  # an internal mass: a sphere's child on a slide of its own
        b for b in range(model.nbody) if model.body_parentid[b] != 0 and model.body_jntnum[b]
    )
    model.body_mass[inner] = 0.0  # W singular on that mass's slide
    for _ in range(3):
        with pytest.raises(mujoco.FatalError, match="positive definite"):
            mujoco.mj_forward(model, data)


def test_an_ill_conditioned_w_is_left_to_the_dense_solve() -> None:
    """An internal mass 1e-8 of the others': P = J_R W^-1 would carry W's condition."""
    spec = mujoco.MjSpec.from_file(str(mjcf.path("line")))
    inner = next(b for b in spec.bodies if b.parent and b.parent.name != "world" and b.joints)
    inner.mass *= 1e-8
    inner.inertia = [v * 1e-8 for v in inner.inertia]
    model = spec.compile()
    data = kick(model, mujoco.MjData(model))
    mujoco.mj_forward(model, data)
    assert plugin_header(data)[I.H_WK] == 0 and plugin_header(data)[I.H_WBUILDS] == 1


def _spheres_in_the_plane(count: int) -> mujoco.MjModel:
    """planar with count - 2 more fluid spheres, each on x and y slides: J has k = 2 count rows."""
    spec = mujoco.MjSpec.from_file(str(mjcf.path("planar")))
    for k in range(count - 2):
        extra = spec.worldbody.add_body(name=f"extra{k}", pos=[8.0 * k, 7.0, 0.0], mass=5.0,
                                        inertia=[2.0] * 3)  # fmt: skip
        for axis in ([1, 0, 0], [0, 1, 0]):
            extra.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
        extra.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0], contype=0,
                       conaffinity=0)  # fmt: skip
        tag_fluid_sphere(extra)
    return spec.compile()


def test_three_spheres_in_the_plane_take_the_fixed_solve() -> None:
    """k = 6 nonzero rows (MAX_ROWS): the fixed solve, and the dense solve's trajectory."""
    model = _spheres_in_the_plane(3)
    data = kick(model, mujoco.MjData(model))
    fixed, builds = _run(model, 300, dense=False, data=data)
    assert plugin_header(data)[I.H_WK] == 6 and builds == 1
    dense, _ = _run(model, 300, dense=True)
    assert np.abs(fixed - dense).max() <= 1e-12 * np.abs(dense).max()


def test_many_rows_take_the_dense_solve() -> None:
    """Four spheres in the plane: J has k = 8 nonzero rows, beyond MAX_ROWS."""
    model = _spheres_in_the_plane(4)
    data = kick(model, mujoco.MjData(model))
    assert plugin_header(data)[I.H_WFIXED] == 1
    mujoco.mj_step(model, data)
    assert plugin_header(data)[I.H_WFIXED] == 0  # for good: the dense solve from here on
