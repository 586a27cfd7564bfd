"""Polynomial damping and tendon armature under the fluid, for every integrator.

A sphere alone in the unbounded fluid, with no ballast, has the constant added mass
A_0 = (2/3) pi rho R^3 in every direction (Lamb, Sec. 92). So it must move exactly as a bare MuJoCo
body of mass m + A_0 under the same integrator: that holds only if the plugin forms the matrix
each integrator solves with (Euler folds the velocity derivative of the joint damping,
polynomial terms included, into it) and every bias force MuJoCo adds (tendon armature adds
ten_J armature (ten_J' q') q', ``mj_tendonBias``). The bare body is the reference: MuJoCo's own
handling of the same damping and tendons.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import hydro_plugin  # noqa: F401  (registers the plugin)
from mjcf import builder, fluid

RHO, R, M = 1.3, 0.7, 2.0
ADDED = 2.0 / 3.0 * np.pi * RHO * R**3
FLUID = """
  <extension><plugin plugin="coupled_spheres.fluid"><instance name="fluid">
    <config key="density" value="{rho}"/><config key="variant" value="paper"/>
    <config key="bodymass" value="shell"/>
  </instance></plugin></extension>"""
MODEL = """
<mujoco>
  <option gravity="0 0 0" timestep="{h}" integrator="{integrator}"/>{fluid}
  <worldbody>
    <site name="anchor" pos="2.5 1.5 0"/>
    <body name="ball">
      <joint name="x" type="slide" axis="1 0 0" damping="0.5"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom size="{R}" mass="{m}" contype="0" conaffinity="0"/>
      <site name="centre"/>{tag}
    </body>
  </worldbody>
  <tendon><spatial name="rope" armature="{armature}"><site site="centre"/><site site="anchor"/>
  </spatial></tendon>
  <actuator><position name="servo" joint="x" kp="4" kv="1"/></actuator>
</mujoco>
"""
INTEGRATORS = ("Euler", "RK4", "implicitfast", "implicit")


def pair(
    integrator: str, armature: float, xml: str = MODEL
) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """(the sphere in the fluid, the bare body of mass m + A_0), otherwise the same model."""
    common = {"h": 2e-3, "integrator": integrator, "R": R, "armature": armature}
    fluid = xml.format(fluid=FLUID.format(rho=RHO), m=M, tag='<plugin instance="fluid"/>',
                         **common)  # fmt: skip
    bare = xml.format(fluid="", m=M + ADDED, tag="", **common)
    return mujoco.MjModel.from_xml_string(fluid), mujoco.MjModel.from_xml_string(bare)


def run(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> np.ndarray:
    out = []
    for k in range(steps):
        data.ctrl[0] = 0.4 * np.sin(3.0 * k * model.opt.timestep)
        mujoco.mj_step(model, data)
        out.append(np.concatenate([data.qpos, data.qvel]))
    return np.array(out)


def start(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qvel[:] = [2.0, -1.2]
    return data


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_polynomial_joint_and_actuator_damping_move_the_sphere_as_its_bare_twin(
    integrator: str,
) -> None:
    """Damping force -v (b + p_1 |v| + p_2 v^2) on x, from the joint and from its servo; set
    before the mjData is made and edited again between steps (both are followed)."""
    fluid, bare = pair(integrator, armature=0.0)
    for model in (fluid, bare):
        model.dof_dampingpoly[0] = [40.0, 3.0]
        model.actuator_dampingpoly[0] = [5.0, 0.0]
    datas = [start(fluid), start(bare)]
    first = [run(model, data, 100) for model, data in zip((fluid, bare), datas, strict=True)]
    for model in (fluid, bare):
        model.dof_dampingpoly[0] = [0.0, 20.0]
    second = [run(model, data, 100) for model, data in zip((fluid, bare), datas, strict=True)]
    speed = np.abs(first[1][:, 2]).max()
    assert speed > 0.1 and abs(first[1][-1, 2]) < 0.5 * speed  # the damping acts
    for ours, theirs in (first, second):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-10)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_tendon_armature_moves_the_sphere_as_its_bare_twin(integrator: str) -> None:
    """A spatial tendon from the centre to a fixed site, with armature: its inertia
    (ten_J^T a ten_J, in MuJoCo's M) and its bias force (mj_tendonBias) both reach the solve."""
    fluid, bare = pair(integrator, armature=3.0)
    datas = [start(fluid), start(bare)]
    ours, theirs = (run(model, data, 300) for model, data in zip((fluid, bare), datas, strict=True))
    free = run(*(lambda m: (m, start(m)))(pair(integrator, armature=0.0)[1]), 300)
    assert np.abs(theirs - free).max() > 1e-2  # the armature changes the motion
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-10)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_split_steps_with_polynomial_damping_move_the_sphere_as_its_bare_twin(
    integrator: str,
) -> None:
    """mj_step1, then the control, then mj_step2 (dm_control's legacy stepping): the plugin
    redoes such a step from the state it started from, which it recovers from the integrated
    one through the integrator's matrix, whose polynomial damping depends on that start q'
    (and an RK4 model, which mj_step2 would step with Euler, is redone as RK4: the twin takes
    mj_step)."""
    fluid, bare = pair(integrator, armature=0.0)
    states = []
    for model, split in ((fluid, True), (bare, False)):
        model.dof_dampingpoly[0] = [40.0, 3.0]
        data = start(model)
        rows = []
        for k in range(150):
            control = 0.4 * np.sin(3.0 * k * model.opt.timestep)
            if split:
                mujoco.mj_step1(model, data)
                data.ctrl[0] = control
                mujoco.mj_step2(model, data)
            else:
                data.ctrl[0] = control
                mujoco.mj_step(model, data)
            rows.append(np.concatenate([data.qpos, data.qvel]))
        states.append(np.array(rows))
    np.testing.assert_allclose(states[0], states[1], rtol=0, atol=1e-10)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_negative_damping_alone_is_explicit_as_in_mujoco(integrator: str) -> None:
    """MuJoCo's Euler integrates damping implicitly only if some dof has positive damping, a
    polynomial term or an actuator; negative damping alone is stepped explicitly, and so must
    the sphere's be (it is its bare twin's)."""
    xml = MODEL.replace('damping="0.5"', 'damping="-0.5"').replace(
        '<actuator><position name="servo" joint="x" kp="4" kv="1"/></actuator>', ""
    )
    ends = []
    for model in pair(integrator, 0.0, xml):
        data = start(model)
        mujoco.mj_step(model, data, 200)
        ends.append(np.concatenate([data.qpos, data.qvel]))
    np.testing.assert_allclose(ends[0], ends[1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("integrator", ["implicitfast", "implicit", "Euler"])
def test_split_steps_beside_a_spinning_free_body_are_exact(integrator: str) -> None:
    """A free body with unequal principal inertias spinning beside two fluid spheres: its
    implicitfast block (mjd_freeMhat, gyroscopic terms) depends on q', so the start of a split
    step (mj_step1, then the applied forces, then mj_step2) is recovered with the start q' in
    the mjData; the split steps then equal mj_step."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0, 0, 0]
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    spec.option.timestep = 2e-3
    fluid.declare_fluid(spec, 1.0, "paper")
    for k, x0 in enumerate((0.0, 3.0)):
        body = spec.worldbody.add_body(name=f"ball{k}", pos=[x0, 0, 0], mass=2.0, ipos=[0, 0, 0],
                                       inertia=[0.8] * 3, explicitinertial=True)  # fmt: skip
        for axis in range(3):
            body.add_joint(name=f"s{k}{axis}", type=mujoco.mjtJoint.mjJNT_SLIDE,
                           axis=np.eye(3)[axis])  # fmt: skip
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0], contype=0,
                      conaffinity=0)  # fmt: skip
        fluid.tag_fluid_sphere(body)
        builder.add_ballast(body, 1.0, 1.0)
    box = spec.worldbody.add_body(name="box", pos=[0, 10, 0], mass=1.0, inertia=[1.0, 2.0, 2.5],
                                  explicitinertial=True, ipos=[0, 0, 0])  # fmt: skip
    box.add_freejoint(name="free")
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[1, 0.5, 0.2], contype=0, conaffinity=0)
    model = spec.compile()
    whole, split = mujoco.MjData(model), mujoco.MjData(model)
    for data in (whole, split):
        data.qvel[9:12] = [3.0, 2.0, 1.0]  # the box's spin
        data.qvel[0] = 0.5
    for k in range(50):
        force = np.zeros(model.nv)
        force[0], force[9] = np.sin(k), 0.3 * np.cos(k)
        whole.qfrc_applied[:] = force
        mujoco.mj_step(model, whole)
        mujoco.mj_step1(model, split)
        split.qfrc_applied[:] = force
        mujoco.mj_step2(model, split)
    np.testing.assert_allclose(split.qvel, whole.qvel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(split.qpos, whole.qpos, rtol=0, atol=1e-12)
