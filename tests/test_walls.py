"""Plane walls by the method of images (issue 11, item 2).

One sphere of radius a at centre height h above a wall: Lamb's series for its added mass,
in units of the isolated (2/3) pi rho a^3, are 1 + (3/8)(a/h)^3 + ... moving normal to the wall
and 1 + (3/16)(a/h)^3 + ... moving along it. The paper's pair terms applied to the sphere and its
image reproduce those leading terms; the ``exact`` variant converges them near the wall (checked
against the independent multipole solver with the image as a second sphere).
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest

import hydro_plugin
from hydro_plugin import exact
from hydro_plugin.state import generalized_inertia, total_energy
from mjcf import builder, fluid, schema

A_RADIUS, RHO, SHELL = 1.0, 1.0, 2.0


def walled(h: float, variant: str = "paper", normal: tuple = (0.0, 0.0, 1.0)) -> mujoco.MjModel:
    """One sphere on x, y, z slides, its centre h above the plane geom "floor" (normal given)."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = 1e-3
    plugin = fluid.declare_fluid(spec, RHO, variant)
    plugin.config = {**plugin.config, schema.WALLS: "floor"}
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, n)
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 1],
                            quat=quat, contype=0, conaffinity=0)  # fmt: skip
    body = spec.worldbody.add_body(name="ball", pos=list(h * n), mass=SHELL, ipos=[0, 0, 0],
                                   inertia=[0.4 * SHELL] * 3, explicitinertial=True)  # fmt: skip
    for axis in ("x", "y", "z"):
        axis_vector = np.eye(3)["xyz".index(axis)]
        body.add_joint(name=axis, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis_vector)
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[A_RADIUS, 0, 0], contype=0, conaffinity=0
    )
    fluid.tag_fluid_sphere(body)
    builder.add_ballast(body, RHO, A_RADIUS)
    return spec.compile()


def added_masses(model: mujoco.MjModel) -> tuple[float, float]:
    """(normal, parallel) added mass in units of the isolated one, from M + A_q (z is normal)."""
    data = mujoco.MjData(model)
    inertia = generalized_inertia(model, data)
    iso = builder.added_mass(RHO, A_RADIUS)
    return (inertia[2, 2] - SHELL) / iso, (inertia[0, 0] - SHELL) / iso


@pytest.mark.parametrize("h", [4.0, 8.0, 16.0])
def test_the_paper_series_with_its_image_gives_lambs_leading_wall_terms(h: float) -> None:
    normal, parallel = added_masses(walled(h))
    x = (A_RADIUS / h) ** 3
    assert normal - 1 == pytest.approx(3 / 8 * x, rel=2 * x)  # + O(x^2)
    assert parallel - 1 == pytest.approx(3 / 16 * x, rel=2 * x)


@pytest.mark.parametrize("h", [1.05, 1.5, 3.0])
def test_exact_wall_terms_are_the_multipole_solution_with_the_image(h: float) -> None:
    normal, parallel = added_masses(walled(h, "exact"))
    centres = np.array([[0.0, 0.0, h], [0.0, 0.0, -h]])
    A2 = exact.added_mass(centres, np.array([A_RADIUS, A_RADIUS]), RHO).A
    R = np.diag([1.0, 1.0, -1.0])
    Jm = np.vstack([np.eye(3), R])
    A = 0.5 * Jm.T @ A2 @ Jm
    iso = builder.added_mass(RHO, A_RADIUS)
    assert normal == pytest.approx(A[2, 2] / iso, rel=1e-8)
    assert parallel == pytest.approx(A[0, 0] / iso, rel=1e-8)
    assert normal > parallel > 1.0  # the wall adds inertia, more for normal motion


def test_a_tilted_wall_is_the_same_wall() -> None:
    """Rotating the whole problem leaves the added mass along the normal unchanged."""
    model = walled(2.0, normal=(1.0, 1.0, 0.0))
    inertia = generalized_inertia(model, mujoco.MjData(model))
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    reference = added_masses(walled(2.0))
    iso = builder.added_mass(RHO, A_RADIUS)
    assert (n @ inertia @ n - SHELL) / iso == pytest.approx(reference[0], rel=1e-12)


def test_coasting_along_a_wall_conserves_energy() -> None:
    model = walled(1.6, "exact")
    data = mujoco.MjData(model)
    data.qvel[:] = [1.0, 0.3, -0.2]  # approaches the wall, then the image pushes it back
    mujoco.mj_forward(model, data)
    e0, worst = total_energy(model, data), 0.0
    for _ in range(1000):
        mujoco.mj_step(model, data)
        worst = max(worst, abs(total_energy(model, data) - e0))
    assert worst < 1e-10 * e0


def test_walls_are_refused_when_unsupported() -> None:
    for walls, message in (("ghost", "not in the model"), ("shell1", "must be a plane")):
        spec = builder.build_spec(builder.line())
        spec.plugins[0].config = {**spec.plugins[0].config, schema.WALLS: walls}
        with pytest.raises(ValueError, match=f"wall geom '{walls}'.*{message}"):
            spec.compile()
    hydro_plugin.check(walled(3.0))


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_a_wall_moved_between_steps_is_refused_naming_it(variant: str) -> None:
    """The image system is made from the walls at init: a wall moved between steps (as a run over
    models with other wall heights in mujoco.rollout would move it) is refused by name, not
    left where it was; the same model stepped on unmoved runs on."""
    model = walled(1.6, variant)
    data = mujoco.MjData(model)
    data.qvel[:] = [0.3, 0.0, -0.2]
    mujoco.mj_step(model, data, 5)
    model.geom_pos[model.geom("floor").id] = [0.0, 0.0, -0.4]
    with pytest.raises(mujoco.FatalError, match="wall geom 'floor' of the fluid moved"):
        mujoco.mj_step(model, data)
    model.geom_pos[model.geom("floor").id] = [0.0, 0.0, 0.0]
    mujoco.mj_resetData(model, data)
    mujoco.mj_step(model, data, 5)
    assert np.isfinite(data.qpos).all()


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_a_sphere_behind_or_inside_a_wall_is_refused_naming_both(variant: str) -> None:
    """The image system is symmetric in the side of the plane, so a sphere behind a wall would
    get the inertia of one in front of it. The fluid is on the side the plane's z axis points
    to: a sphere behind or inside the wall at qpos0 is refused by name; one touching it is valid
    (paper; exact chooses its degree at qpos0 and needs it apart); and a state set behind the
    wall later is refused at the step, naming both."""
    with pytest.raises(ValueError, match="'ball' is inside or behind wall 'floor' at qpos0"):
        walled(-3.0, variant)
    if variant == "paper":
        hydro_plugin.check(walled(A_RADIUS))  # touching
    model = walled(3.0, variant)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for z in (-3.0 - 3.0, 0.8 * A_RADIUS - 3.0):  # behind it, and into it past a soft contact
        data.qpos[2] = z
        with pytest.raises(mujoco.FatalError, match="sphere 'ball' passed into wall 'floor'"):
            mujoco.mj_forward(model, data)
    data.qpos[2] = 0.9 * A_RADIUS - 3.0  # a soft contact's overlap: runs
    mujoco.mj_forward(model, data)
    assert np.isfinite(data.qacc).all()


def test_a_ballast_edited_beside_a_wall_is_named_for_what_it_is() -> None:
    """The message rows of the walls follow the ballasts': a ballast weighed between steps is
    refused with its own message (it was reported as a sphere passing into the wall)."""
    model = walled(4.0)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    model.body_gravcomp[model.body("ball_added_mass").id] = 0.5
    with pytest.raises(mujoco.FatalError, match="'ball_added_mass' has mass and a gravcomp"):
        mujoco.mj_step(model, data)


def _plane_warnings(spec: mujoco.MjSpec) -> list[str]:
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mujoco.MjData(spec.compile())
    return [str(w.message) for w in caught if "not declared as walls" in str(w.message)]


@pytest.mark.parametrize(
    ("case", "warned"),
    [("colliding", True), ("scenery", False), ("declared", False), ("contacts off", False),
     ("constraints off", False), ("excluded", False), ("bits apart", False),
     ("explicit pair", True)],
)  # fmt: skip
def test_a_plane_that_can_touch_the_spheres_but_is_not_a_wall_is_named(
    case: str, warned: bool
) -> None:
    """A plane the spheres can touch (its collision bits meet theirs, or an explicit contact
    pair joins them, contacts enabled) but the flow does not see warns, naming it; a declared
    wall, a plane without collisions (scenery), with contacts disabled, or whose bits never
    meet the spheres' does not."""
    spec = builder.build_spec(builder.line())
    bits = {"scenery": 0, "explicit pair": 0, "bits apart": 2}.get(case, 1)
    spec.worldbody.add_geom(name="seabed", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, -3],
                            size=[20, 20, 1], contype=bits, conaffinity=bits)  # fmt: skip
    if case == "declared":
        spec.plugins[0].config = {**spec.plugins[0].config, schema.WALLS: "seabed"}
    if case == "contacts off":
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    if case == "constraints off":
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    if case == "excluded":  # the world and both spheres' bodies
        for body in ("sphere1", "sphere2"):
            spec.add_exclude(bodyname1="world", bodyname2=body)
    if case == "explicit pair":
        spec.add_pair(geomname1="seabed", geomname2="shell1")
    texts = _plane_warnings(spec)
    assert bool(texts) == warned
    assert not warned or "'seabed'" in texts[0]


@pytest.mark.parametrize("through", ["MjData", "dm_control"])
def test_a_load_warning_names_the_users_line(through: str) -> None:
    """The warning is raised inside the plugin's init, which MuJoCo calls from MjData() (from
    dm_control's Physics, in its own frames); it is attributed to the caller's line, not to the
    plugin's module or dm_control's."""
    import warnings

    from dm_control import mujoco as dm_mujoco

    spec = builder.build_spec(builder.line())
    spec.worldbody.add_geom(name="seabed", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, -3],
                            size=[20, 20, 1])  # fmt: skip
    model, xml = spec.compile(), spec.to_xml()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if through == "MjData":
            line = sys._getframe().f_lineno + 1
            mujoco.MjData(model)
        else:
            line = sys._getframe().f_lineno + 1
            dm_mujoco.Physics.from_xml_string(xml)
    found = [w for w in caught if "not declared as walls" in str(w.message)]
    assert found and all((w.filename, w.lineno) == (__file__, line) for w in found)
