"""The ballast (mjcf.schema) only splits the fluid's inertia between MuJoCo's bodies and the
plugin: MuJoCo carries its body_mass, the plugin the rest of the fluid's inertia. An edit of a
ballast's mass between steps moves inertia from one side to the other, and must leave the
motion as it was (the plugin reads the ballast's mass at every evaluation)."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest
from helpers import kick, trajectory

import mjcf
from mjcf import builder
from mjcf.swarm import swarm_spec


def _ballasts(model: mujoco.MjModel) -> list[int]:
    """Tagged bodies without geoms: the ballasts."""
    return [
        b for b in range(model.nbody) if model.body_plugin[b] >= 0 and model.body_geomnum[b] == 0
    ]


def _spec(case: str) -> mujoco.MjSpec:
    if case == "swarm":  # free spheres, solved in sphere space
        return swarm_spec(4)
    return builder.build_spec(builder.line_compliant(integrator=case))


@pytest.mark.parametrize("case", ["euler", "rk4", "swarm"])
def test_a_ballast_edited_between_steps_leaves_the_motion(case: str) -> None:
    spec = _spec(case)
    runs, inertia = [], []
    for edit in (False, True):
        model = spec.compile()
        ballasts = _ballasts(model)
        assert ballasts, "the builder gives every sphere a ballast"
        data = kick(model, mujoco.MjData(model))
        first = trajectory(model, 50, data)
        if edit:
            model.body_mass[ballasts] *= 0.3
            mujoco.mj_setConst(model, mujoco.MjData(model))
        rest = trajectory(model, 150, data)
        mujoco.mj_forward(model, data)
        inertia.append(data.M.copy())
        runs.append(np.concatenate([first, rest]))
    assert np.abs(inertia[0] - inertia[1]).max() > 0.1  # MuJoCo carries less after the edit
    scale = np.abs(runs[0]).max()
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-11 * scale)


def _edit_fails(model: mujoco.MjModel, edit, match: str) -> None:
    """Step, make `edit(model, ballast)` of the first ballast, and expect the next step to fail
    with a message that names that ballast and matches `match`."""
    ballast = _ballasts(model)[0]
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, ballast)
    data = kick(model, mujoco.MjData(model))
    trajectory(model, 5, data)
    edit(model, ballast)
    with pytest.raises(mujoco.FatalError, match=rf"fluid ballast '{name}' {match}"):
        mujoco.mj_step(model, data)


@pytest.mark.parametrize("case", ["euler", "swarm"])
def test_a_ballast_made_heavy_between_steps_is_refused_by_name(case: str) -> None:
    """Init requires gravcomp = 1 of a ballast with mass (fluid inertia has no weight); an edit
    of it between steps must not let MuJoCo weigh the ballast silently."""

    def weigh(model: mujoco.MjModel, ballast: int) -> None:
        model.body_gravcomp[ballast] = 0.0

    _edit_fails(_spec(case).compile(), weigh, "has mass and a gravcomp other than 1")


def test_a_ballast_moved_off_its_sphere_between_steps_is_refused_by_name() -> None:
    """Init requires a ballast at its sphere's centre; on a free sphere, a ballast moved off it
    would add rotational inertia that the fluid does not have."""

    def move(model: mujoco.MjModel, ballast: int) -> None:
        model.body_pos[ballast] = [0.2, 0.0, 0.0]

    _edit_fails(swarm_spec(2).compile(), move, "left the centre of sphere")


@pytest.mark.parametrize("case", ["euler", "swarm"])
def test_a_ballast_given_rotational_inertia_between_steps_is_refused_by_name(case: str) -> None:
    """Init requires a point mass (the fluid adds no rotational inertia to a sphere); a new
    body_inertia between steps, as randomizing every body's inertia gives, would add some
    (a helper measured a free sphere's spin acceleration 0.556 for 1.25)."""

    def spin(model: mujoco.MjModel, ballast: int) -> None:
        model.body_inertia[ballast] = [1.0, 1.0, 1.0]

    _edit_fails(_spec(case).compile(), spin, "has rotational inertia")


def _stepped_sphere() -> tuple:
    """(model, data, geom, name): the model of _spec("euler") after five steps, and the geom
    and body name of its first fluid sphere."""
    model = _spec("euler").compile()
    sphere = next(
        b for b in range(model.nbody) if model.body_plugin[b] >= 0 and model.body_geomnum[b]
    )
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, sphere)
    data = kick(model, mujoco.MjData(model))
    trajectory(model, 5, data)
    return model, data, int(model.body_geomadr[sphere]), name


@pytest.mark.parametrize("radius", [0.0, -1.0, np.nan, np.inf])
def test_a_radius_made_invalid_between_steps_is_refused_by_name(radius: float) -> None:
    """A sphere's geom_size that is not a positive finite number is refused at the next step
    under every variant, naming the sphere (init refuses it too)."""
    model, data, geom, name = _stepped_sphere()
    model.geom_size[geom, 0] = radius
    with pytest.raises(
        mujoco.FatalError, match=rf"fluid sphere '{name}' has a radius .* not a positive"
    ):
        mujoco.mj_step(model, data)


@pytest.mark.parametrize("kind", ["box", "capsule"])
def test_a_sphere_geom_made_another_type_between_steps_is_refused_by_name(kind: str) -> None:
    """A fluid sphere's geom_type edited to another shape is refused at the next step, naming
    the sphere (init refuses it too): the fluid would otherwise go on treating it as a sphere
    of its geom_size[0]."""
    model, data, geom, name = _stepped_sphere()
    model.geom_type[geom] = getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}")
    with pytest.raises(mujoco.FatalError, match=rf"fluid sphere '{name}' .* no longer a sphere"):
        mujoco.mj_step(model, data)


def test_an_edit_that_keeps_the_ballast_weightless_is_accepted() -> None:
    """gravcomp may differ from 1 on a massless ballast, and a ballast's mass may change while
    its gravcomp is 1: neither is refused."""
    model = _spec("euler").compile()
    ballast = _ballasts(model)[0]
    data = kick(model, mujoco.MjData(model))
    trajectory(model, 5, data)
    model.body_mass[ballast] = 0.0
    model.body_gravcomp[ballast] = 0.0
    mujoco.mj_setConst(model, mujoco.MjData(model))
    assert np.isfinite(trajectory(model, 20, data)).all()


def test_a_ballast_moved_on_a_sphere_that_only_translates_leaves_the_motion() -> None:
    """On a sphere whose joints are slides, a welded point mass has the same inertia wherever
    on the body it sits: moving its ballast between steps changes nothing."""
    model = _spec("euler").compile()
    runs = []
    for edit in (False, True):
        data = kick(model, mujoco.MjData(model))
        first = trajectory(model, 20, data)
        if edit:
            model.body_pos[_ballasts(model)[0]] = [0.0, 0.2, 0.1]
        runs.append(np.concatenate([first, trajectory(model, 100, data)]))
    np.testing.assert_array_equal(runs[1], runs[0])


def _line(ballast: bool) -> mujoco.MjModel:
    """The paper's line model (shells of 1e-9), with or without its ballasts."""
    spec = mujoco.MjSpec.from_file(str(mjcf.path("line")))
    return (spec if ballast else builder.remove_ballasts(spec)).compile()


def test_a_light_shell_without_a_ballast_warns_naming_it() -> None:
    """Without a ballast MuJoCo divides the fluid's force by the shell's own mass, so rounding
    grows by added mass / shell mass (1e10 for the paper's shells): the run drifts from the
    one with ballasts (which carry that inertia in MuJoCo's M) by far more than rounding, and
    the plugin says so when the model is made, naming each sphere."""
    with pytest.warns(RuntimeWarning, match="fluid sphere 'sphere1' has no ballast") as record:
        bare = _line(ballast=False)
    assert any("'sphere2'" in str(w.message) for w in record)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        ballasted = _line(ballast=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (each MjData of `bare` warns again)
        runs = [trajectory(model, 1000) for model in (bare, ballasted)]
    assert np.abs(runs[0] - runs[1]).max() > 1e-8  # what the warning is about


def test_a_light_sphere_welded_to_a_heavy_body_does_not_warn() -> None:
    """What MuJoCo divides by is the mass of the rigid body that carries the sphere: a light
    sphere welded to a heavy carrier needs no ballast."""
    xml = """<mujoco><extension><plugin plugin="coupled_spheres.fluid"><instance name="fluid">
      <config key="density" value="1.0"/></instance></plugin></extension><worldbody>
      <body name="carrier"><joint name="x" type="slide" axis="1 0 0"/>
        <geom type="box" size="0.2 0.2 0.2" mass="10"/>
        <body name="ball" pos="0 0 2"><plugin instance="fluid"/>
          <geom type="sphere" size="1" mass="1e-9"/></body></body>
      <body name="other" pos="4 0 0"><joint type="slide" axis="1 0 0"/><plugin instance="fluid"/>
        <geom type="sphere" size="1" mass="5"/></body>
    </worldbody></mujoco>"""
    with warnings.catch_warnings():  # (the spheres may touch: the constraints' warning is due)
        warnings.filterwarnings("error", "fluid sphere .* and the rigid body", RuntimeWarning)
        model = mujoco.MjModel.from_xml_string(xml)
        assert np.isfinite(trajectory(model, 10)).all()


def test_an_untagged_ballast_warns_that_the_added_mass_is_counted_twice() -> None:
    """A ballast written without its <plugin instance> tag is an ordinary body to the plugin:
    MuJoCo carries its mass A_0 and the plugin adds A_0 besides. The load warns naming it, and
    the motion shows why: a free sphere pushed by F accelerates at F / (m + 2 A_0), not
    F / (m + A_0)."""
    spec = swarm_spec(1)
    ballast = next(b for b in spec.bodies if b.name.endswith("added_mass"))
    ballast.plugin.active = False
    with pytest.warns(RuntimeWarning, match=rf"body '{ballast.name}' .* shaped like a ballast"):
        model = spec.compile()
    tagged = swarm_spec(1).compile()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the tagged model does not warn
        mujoco.MjData(tagged)
    accelerations = []
    for m in (model, tagged):
        d = mujoco.MjData(m)
        d.qfrc_applied[0] = 1.0
        mujoco.mj_forward(m, d)
        accelerations.append(d.qacc[0])
    shell = model.body_mass[model.body(ballast.name).parentid[0]]
    A_0 = model.body_mass[model.body(ballast.name).id]
    assert accelerations[0] == pytest.approx(1.0 / (shell + 2 * A_0), rel=1e-12)
    assert accelerations[1] == pytest.approx(1.0 / (shell + A_0), rel=1e-12)


def test_a_weightless_point_mass_off_the_centre_is_not_taken_for_a_ballast() -> None:
    """A mechanism's weightless point mass welded 0.6 R off a free sphere's centre is not a
    ballast (a ballast on a sphere that can turn must sit at its centre): no warning."""
    spec = swarm_spec(1)
    ballast = next(b for b in spec.bodies if b.name.endswith("added_mass"))
    sphere = ballast.parent
    radius = next(g for g in sphere.geoms).size[0]
    extra = sphere.add_body(name="eccentric", pos=[0.6 * radius, 0.0, 0.0], gravcomp=1.0)
    extra.mass, extra.inertia = 0.01, [0.0, 0.0, 0.0]
    extra.explicitinertial = True
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mujoco.MjData(spec.compile())
