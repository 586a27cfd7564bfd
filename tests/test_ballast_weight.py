"""The ballast has no weight: a lone sphere falls as the physics says, whatever MuJoCo carries.

Specification (docs/design.md, mass convention; mjcf/schema.py). In an ideal fluid at rest a
lone sphere of shell mass m and radius R has the isolated added mass A_0 = (2/3) pi rho R^3
(the d -> infinity limit of Eq. 3): inertia, not weight. The model has no hydrostatic pressure,
so no buoyancy either, and gravity weighs the shell alone: the sphere accelerates at
g m / (m + A_0), on a slide joint as on a free joint. A ballast (a tagged point mass carrying A_0
in MuJoCo's own mass matrix) is bookkeeping and must change nothing, so the acceleration is the
same with and without it; MuJoCo weighs every body, and the ballast's gravcomp="1" cancels its
weight, so a ballast without it is refused by name when the model is loaded.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hydro_plugin  # noqa: F401  (registers the fluid plugin)
from mjcf import builder
from mjcf.fluid import declare_fluid, tag_fluid_sphere

RHO, R, SHELL = 1.3, 0.8, 0.7
GRAVITY = np.array([0.0, 0.0, -9.81])
FALL = GRAVITY * SHELL / (SHELL + 2.0 / 3.0 * math.pi * RHO * R**3)


def _sphere(joint: str, ballast: str) -> mujoco.MjSpec:
    """One sphere (shell mass SHELL, radius R) in a fluid of density RHO under gravity -z, on a
    vertical slide joint or a free joint; `ballast`: ``"builder"`` (mjcf.builder.add_ballast),
    ``"none"``, or ``"weighed"`` (the builder's with its gravcomp set to 0)."""
    spec = mujoco.MjSpec()
    spec.option.gravity = list(GRAVITY)
    declare_fluid(spec, RHO, "paper")
    body = spec.worldbody.add_body(
        name="ball", pos=[0.3, -0.2, 1.0], mass=SHELL, ipos=[0.0, 0.0, 0.0],
        inertia=[0.4 * SHELL * R**2] * 3, explicitinertial=True,
    )  # fmt: skip
    if joint == "free":
        body.add_freejoint(name="free")
    else:
        body.add_joint(name="z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R, 0, 0], condim=1)
    tag_fluid_sphere(body)
    if ballast != "none":
        added = builder.add_ballast(body, RHO, R)
        if ballast == "weighed":
            added.gravcomp = 0.0
    return spec


def _centre_acceleration(model: mujoco.MjModel) -> np.ndarray:
    """The world acceleration of the sphere's centre, released at rest (so J' q' = 0)."""
    data = mujoco.MjData(model)
    if model.nq == 7:
        data.qpos[3:7] = [np.cos(0.35), np.sin(0.35) * 0.6, 0.0, np.sin(0.35) * 0.8]  # tilted
    mujoco.mj_forward(model, data)
    if model.nv == 1:
        return np.array([0.0, 0.0, data.qacc[0]])
    body = model.body("ball").id
    jac = np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jac, None, data.xpos[body], body)
    return jac @ data.qacc


@pytest.mark.parametrize("joint", ["slide", "free"])
@pytest.mark.parametrize("ballast", ["builder", "none"])
def test_a_lone_sphere_falls_at_g_m_over_m_plus_added_mass(joint: str, ballast: str) -> None:
    model = _sphere(joint, ballast).compile()
    assert model.nbody == (3 if ballast == "builder" else 2)
    acceleration = _centre_acceleration(model)
    print(f"{joint}, ballast {ballast}: a_z {acceleration[2]:.15g}, expected {FALL[2]:.15g}")
    np.testing.assert_allclose(acceleration, FALL, rtol=0.0, atol=1e-10)


def test_a_heavy_shell_without_ballast_falls_at_the_same_law() -> None:
    """A shell twice A_0 (MuJoCo's mass matrix well conditioned without a ballast)."""
    spec = _sphere("slide", "none")
    heavy = 2.0 * 2.0 / 3.0 * math.pi * RHO * R**3
    spec.body("ball").mass = heavy
    acceleration = _centre_acceleration(spec.compile())
    expected = GRAVITY[2] * heavy / (heavy + heavy / 2.0)  # g m / (m + A_0) = 2 g / 3
    assert acceleration[2] == pytest.approx(expected, rel=0.0, abs=1e-10)


@pytest.mark.parametrize("joint", ["slide", "free"])
@pytest.mark.filterwarnings("ignore:fluid plugin:RuntimeWarning")  # init warns what compile refuses
def test_a_ballast_that_mujoco_would_weigh_is_refused_naming_it(joint: str) -> None:
    spec = _sphere(joint, "weighed")
    with pytest.raises(ValueError, match=r"ballast 'ball_added_mass'.*gravcomp=\"1\""):
        spec.compile()  # MuJoCo's compile runs a forward pass: the plugin's init refuses it
    spec.option.gravity = [0.0, 0.0, 0.0]  # structural: refused whatever the gravity
    with pytest.raises(ValueError, match="ball_added_mass"):
        spec.compile()
