"""Bad input gets a clear error naming the body, joint, actuator or field; nothing fails silently.

A wrong declaration in MJCF is refused when MuJoCo compiles the file (its compiler runs a forward
evaluation, where the plugin raises). A model edited into a wrong one after compilation is
refused by ``hydro_plugin.check`` (DeclarationError) and, when stepped with MuJoCo alone, by the
plugin's first force evaluation (``mujoco.FatalError`` with the same message).
"""

from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
import pytest

import hydro_plugin
import mjcf
from comparisons.mujoco_rollout import rollout
from comparisons.paper_inputs import fig2_inputs
from hydro_plugin.state import set_zero_sphere_momenta
from mjcf import builder

LINE = mjcf.path("line").read_text()
DENSITY = '<config key="density" value="1.0" />'


def edit(old: str, new: str, count: int = 1) -> str:
    assert old in LINE
    return LINE.replace(old, new, count)


BAD_FILES = {
    "missing density": (edit(DENSITY, ""), r"instance 'fluid' has no density"),
    "zero density": (edit(DENSITY, DENSITY.replace("1.0", "0")), r"'density' must be a positive"),
    "text density": (edit(DENSITY, DENSITY.replace("1.0", "abc")), r"'density'.*'abc'"),
    "nan density": (edit(DENSITY, DENSITY.replace("1.0", "nan")), r"'density'.*'nan'"),
    "unknown variant": (edit('value="paper"', 'value="milne"'), r"'variant' is 'milne'"),
    "unknown bodymass": (edit('value="shell"', 'value="hull"'), r"'bodymass' is 'hull'"),
    "legacy bodymass": (
        edit('value="shell"', 'value="shell+added"'),
        r'bodymass="shell\+added".*hydro_plugin.upgrade',
    ),
    "no tagged body": (edit('<plugin instance="fluid" />', "", 4), r"tags no body"),
    "no sphere geom": (
        edit('<geom name="shell2" size="2"', '<geom name="shell2" type="box" size="2 2 2"'),
        r"'sphere2' must hold exactly one sphere geom",
    ),
    "mocap sphere": (
        edit('name="sphere1" pos="-4 0 0">', 'name="sphere1" pos="-4 0 0" mocap="true">'),
        r"mocap",
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_a_bad_file_does_not_compile_and_the_error_names_the_culprit(case: str) -> None:
    xml, message = BAD_FILES[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the plugin also warns at init
        with pytest.raises((ValueError, mujoco.FatalError), match=message):
            mujoco.MjModel.from_xml_string(xml)


def test_the_good_file_compiles() -> None:
    """The edits above are the only thing wrong with those files."""
    hydro_plugin.check(mujoco.MjModel.from_xml_string(LINE))


def test_spheres_on_two_fluid_instances_are_refused_naming_both() -> None:
    """One fluid couples every sphere; spheres declared on two instances would each be solved
    without the others (no coupling at all between the instances), so such a model is refused,
    whether written so or made by joining two files with MjSpec.attach."""
    second = LINE.replace("</instance>", "</instance><instance name=\"other\">"
                          + DENSITY + "</instance>", 1)  # fmt: skip
    parts = second.rsplit('<plugin instance="fluid" />', 2)  # sphere2 and its ballast move
    two = '<plugin instance="other" />'.join(parts)
    joined = mujoco.MjSpec.from_string(LINE)
    frame = joined.worldbody.add_frame(pos=[0, 12, 0])
    joined.attach(mujoco.MjSpec.from_string(LINE), prefix="b_", frame=frame)
    for compile_, names in (
        (lambda: mujoco.MjModel.from_xml_string(two), "'fluid', 'other'"),
        (joined.compile, "'fluid', 'b_fluid'"),
    ):
        message = f"2 instances of the fluid plugin \\({names}\\).*would not feel each other"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the plugin also warns at init
            with pytest.raises((ValueError, mujoco.FatalError), match=message):
                compile_()


def test_two_files_joined_as_the_error_says_are_one_fluid() -> None:
    """The remedy the error gives for MjSpec.attach: the child's instance deleted before
    attaching, its spheres tagged with the parent's. All four spheres are then one fluid: a
    force on a sphere of the first file accelerates those of the second."""
    from mjcf.fluid import tag_fluid_sphere

    parent, child = mujoco.MjSpec.from_string(LINE), mujoco.MjSpec.from_string(LINE)
    for plugin in list(child.plugins):
        child.delete(plugin)
    parent.attach(child, prefix="b_", frame=parent.worldbody.add_frame(pos=[0, 6, 0]))
    for body in parent.bodies:
        if body.plugin.name == "b_fluid":  # (attach prefixed the deleted instance's name)
            tag_fluid_sphere(body)
    model = parent.compile()
    assert len(hydro_plugin.check(model).spheres) == 4
    data = mujoco.MjData(model)
    data.xfrc_applied[model.body("sphere1").id, 0] = 1.0
    mujoco.mj_forward(model, data)
    other = model.jnt_dofadr[model.body("b_sphere1").jntadr[0]]
    assert abs(data.qacc[other]) > 1e-4  # through the fluid alone (no contact, no gravity)


def edited(change) -> mujoco.MjModel:
    model = mjcf.load("line")
    change(model)
    return model


EDITS = {
    "ballast inertia": (
        lambda m: m.body_inertia.__setitem__(m.body("sphere2_added_mass").id, 1.0),
        r"ballast 'sphere2_added_mass'.*must be a point mass",
    ),
    "ballast off centre": (
        lambda m: m.body_pos.__setitem__(m.body("sphere1_added_mass").id, [0.5, 0, 0]),
        r"ballast 'sphere1_added_mass'.*must sit at the centre of sphere 'sphere1'",
    ),
    "radius": (
        lambda m: m.geom_size.__setitem__((m.geom("shell1").id, 0), -2.0),
        r"'sphere1': radius \(geom size\) must be positive",
    ),
    "geom type": (
        lambda m: m.geom_type.__setitem__(m.geom("shell2").id, mujoco.mjtGeom.mjGEOM_BOX),
        r"'sphere2' must hold exactly one sphere geom",
    ),
}


@pytest.mark.parametrize("case", list(EDITS))
def test_an_edited_model_is_refused_by_check_and_by_mujoco_alone(case: str) -> None:
    change, message = EDITS[case]
    model = edited(change)
    with pytest.raises(hydro_plugin.DeclarationError, match=message):
        hydro_plugin.check(model)
    with pytest.warns(RuntimeWarning, match=message):
        data = mujoco.MjData(model)  # MuJoCo only learns "init failed": the plugin defers
    with pytest.raises(mujoco.FatalError, match=message):
        mujoco.mj_step(model, data)
    with pytest.raises(mujoco.FatalError, match=message):
        mujoco.mj_forward(model, data)


def test_builder_refuses_bad_parameters() -> None:
    for kwargs, message in [
        ({"rho": 0.0}, "rho"),
        ({"rho": math.nan}, "rho"),
        ({"R": (0.0, 2.0)}, "sphere1: radius"),
        ({"x0": (-1.0, 1.0)}, "sphere1 and sphere2 overlap"),
        ({"variant": "milne"}, "variant"),
        ({"integrator": "implicitfast"}, "the builder writes integrator .*, not 'implicitfast'"),
    ]:
        with pytest.raises(ValueError, match=message):
            builder.build_spec(builder.line(**kwargs))


def test_spheres_moved_onto_each_other_are_refused() -> None:
    overlapping = mujoco.MjModel.from_xml_string(edit('pos="4 0 0"', 'pos="-0.5 0 0"'))
    with pytest.raises(hydro_plugin.DeclarationError, match="'sphere1' and 'sphere2' overlap"):
        hydro_plugin.check(overlapping)
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qpos[model.joint("x2").qposadr[0]] = -1.0
    with pytest.raises(hydro_plugin.DeclarationError, match="'sphere1' and 'sphere2' overlap"):
        set_zero_sphere_momenta(model, data)
    data.qpos[model.joint("x1").qposadr[0]] = 4.0  # sphere1 on sphere2's centre
    data.qpos[model.joint("x2").qposadr[0]] = 4.0
    with pytest.raises(mujoco.FatalError, match="'sphere1' and 'sphere2' have coincident centres"):
        mujoco.mj_forward(model, data)
    mujoco.mj_forward(model, mujoco.MjData(model))  # a fresh state is fine again



def test_a_refusal_naming_long_bodies_is_whole() -> None:
    """The plugin's messages are as long as the longest (MuJoCo's 1024-byte subject at most):
    with 80-character sphere names the overlap refusal ends with its cause (at a fixed 256
    bytes it had been cut to '... the stat')."""
    spec = builder.build_spec(builder.line())
    long = {"sphere1": "left_" + "a" * 75, "sphere2": "right_" + "b" * 74}
    for body in spec.bodies:
        body.name = long.get(body.name, body.name)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[model.joint("x2").qposadr[0]] = data.qpos[model.joint("x1").qposadr[0]] + 0.5
    with pytest.raises(mujoco.FatalError) as refused:
        mujoco.mj_forward(model, data)
    text = str(refused.value)
    assert f"'{long['sphere1']}' and '{long['sphere2']}' overlap" in text
    assert text.endswith("the state is not physical") and len(text) > 256

# ------------------------------------------------------------------ unsupported settings
def test_an_unsupported_option_is_named() -> None:
    model = mjcf.load("line")
    model.opt.noslip_iterations = 2
    with pytest.raises(hydro_plugin.DeclarationError, match="noslip"):
        hydro_plugin.check(model)
    model.opt.noslip_iterations = 0
    hydro_plugin.check(model)


def test_data_made_under_an_unsupported_option_works_once_it_is_fixed() -> None:
    """Options are checked at every force evaluation: data made while one was unsupported is not
    broken for good."""
    model = mjcf.load("line")
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        data = mujoco.MjData(model)
    with pytest.raises(mujoco.FatalError, match="sleep"):
        mujoco.mj_step(model, data)
    model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    mujoco.mj_step(model, data)


def test_sleeping_islands_are_refused() -> None:
    model = mjcf.load("line")
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    with pytest.raises(hydro_plugin.DeclarationError, match="sleep"):
        hydro_plugin.check(model)
    with pytest.raises(mujoco.FatalError, match="sleep"):
        mujoco.mj_step(model, mujoco.MjData(model))


def test_a_step_without_the_passive_stage_is_refused() -> None:
    """Disabling springs and dampers makes MuJoCo skip the passive stage, plugins included:
    the fluid would be silently absent, so the step raises instead."""
    model = mjcf.load("line")
    model.opt.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_SPRING | mujoco.mjtDisableBit.mjDSBL_DAMPER
    )
    with pytest.raises(mujoco.FatalError, match=r"^fluid plugin: .*(stale|not computed)"):
        mujoco.mj_step(model, mujoco.MjData(model))


# ------------------------------------------------------------------ bad states and inputs
def test_non_finite_velocity_names_the_joint() -> None:
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    data.qvel[model.joint("xi2").dofadr[0]] = math.nan
    # MuJoCo checks the state first: it warns and resets, it does not go on silently
    mujoco.mj_step(model, data)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1
    # with MuJoCo's auto-reset off, the plugin is the one that stops and names the joint
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    data.qvel[model.joint("xi2").dofadr[0]] = math.nan
    with pytest.raises(mujoco.FatalError, match="non-finite qvel of joint 'xi2'"):
        mujoco.mj_step(model, data)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_control_names_the_actuator(value: float) -> None:
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.ctrl[1] = value
    with pytest.raises(mujoco.FatalError, match="non-finite ctrl of actuator 'servo_xi2'"):
        mujoco.mj_step(model, data)


def test_non_finite_input_is_caught_in_a_rollout() -> None:
    class Broken:
        def value(self, t: float) -> float:
            return math.nan if t > 0.01 else 0.0

        def rate(self, t: float) -> float:
            return 0.0

        def accel(self, t: float) -> float:
            return 0.0

    inputs = {"xi1": Broken(), "xi2": fig2_inputs()["xi2"]}
    with pytest.raises(mujoco.FatalError, match="ctrl of actuator 'servo_xi1'"):
        rollout(mjcf.load("line"), inputs, 0.1)


def test_rollout_stops_on_a_mujoco_warning() -> None:
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qvel[model.joint("x1").dofadr[0]] = 1e11  # above mjMAXVAL: MuJoCo flags a bad velocity
    with pytest.raises(RuntimeError, match="mjWARN_BADQVEL"):
        rollout(model, {}, 0.01, data=data)


def test_rollout_input_for_an_unknown_or_passive_joint() -> None:
    with pytest.raises(KeyError, match="'xi9'"):
        rollout(mjcf.load("line"), {"xi9": fig2_inputs()["xi1"]}, 0.01)
    with pytest.raises(KeyError, match="'xi2' has no servo"):
        rollout(mjcf.load("line_compliant"), {"xi2": fig2_inputs()["xi1"]}, 0.01)


def test_a_model_without_the_fluid_is_told_how_to_declare_it() -> None:
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    with pytest.raises(hydro_plugin.DeclarationError, match="no instance of the fluid plugin"):
        hydro_plugin.check(model)


def test_finite_difference_linearisation_refuses_rather_than_drop_the_fluid() -> None:
    """mjd_transitionFD perturbs controls with mj_stepSkip past the passive stage: the fluid
    force would be stale, so the plugin stops it with a message that says so."""
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qvel[:] = 0.3
    mujoco.mj_forward(model, data)
    A = np.zeros((2 * model.nv, 2 * model.nv))
    B = np.zeros((2 * model.nv, model.nu))
    with pytest.raises(mujoco.FatalError, match="mj_stepSkip"):
        mujoco.mjd_transitionFD(model, data, 1e-6, True, A, B, None, None)


def test_spheres_that_touch_at_the_start_are_a_valid_state() -> None:
    """Touching is not overlapping: the coefficients are held at contact, so a model that starts
    with two spheres in contact compiles, passes the checks and runs. Under ``exact`` its inertia
    along the line is the contact closed form (Cs, Cc of two equal spheres in units of rho x
    volume: Cs + Cc = (9/8) zeta(3) - 1, Cs - Cc = (3/2) zeta(3) - 1)."""
    from scipy.special import zeta

    from hydro_plugin.state import generalized_inertia

    model = builder.build_model(builder.line(variant="exact", x0=(-2.0, 2.0)))  # R = 2, 2
    fluid = hydro_plugin.check(model)
    data = mujoco.MjData(model)
    set_zero_sphere_momenta(model, data)
    mujoco.mj_step(model, data, 20)
    assert np.isfinite(data.qpos).all()
    mujoco.mj_resetData(model, data)
    mujoco.mj_kinematics(model, data)
    gap = np.linalg.norm(np.diff(data.geom_xpos[fluid.geoms], axis=0)) - fluid.radii.sum()
    assert gap == 0.0
    x = [model.joint(f"x{k}").dofadr[0] for k in (1, 2)]
    inertia = generalized_inertia(model, data)[np.ix_(x, x)]
    # what x_k carries besides the fluid: the shell and the internal mass
    shells = [model.body(f"sphere{k}").mass[0] + model.body(f"mass{k}").mass[0] for k in (1, 2)]
    rho_volume = fluid.rho * 4.0 / 3.0 * np.pi * 2.0**3
    Cs = ((9 / 8 + 3 / 2) * zeta(3) - 2) / 2
    Cc = ((9 / 8 - 3 / 2) * zeta(3)) / 2
    expected = rho_volume * np.array([[Cs, Cc], [Cc, Cs]]) + np.diag(shells)
    np.testing.assert_allclose(inertia, expected, rtol=1e-6)


#: One paper-variant fluid of density 1, shell masses (the two models below).
DECLARATION = """
  <extension><plugin plugin="coupled_spheres.fluid"><instance name="fluid">
    <config key="density" value="1"/><config key="variant" value="paper"/>
    <config key="bodymass" value="shell"/>
  </instance></plugin></extension>
"""

FIN = """
<mujoco>
{declaration}  <worldbody>
    <body name="finned"><joint type="slide" axis="1 0 0"/><geom size="1" mass="2"/>
      <plugin instance="fluid"/>
      <body name="mount" pos="0 {offset} 0" euler="0 0 0.3">
        <geom name="fin" type="box" size="{size}" mass="0.1" {visual}/></body></body>
  </worldbody>
</mujoco>
"""


def test_a_colliding_geom_reaching_outside_a_fluid_sphere_warns_naming_it() -> None:
    """The fluid is solved for the sphere alone: a fin that sticks out into the fluid (and
    collides, so it is a physical part; here on a body welded to the sphere's) moves fluid the
    model does not see. That is said, not
    silent; a part inside the shell, or a visual geom, is not in the fluid."""
    cases = [
        (("0.05 1.5 1.5", 1.0, ""), True),  # a fin out of the sphere
        (("0.05 1.5 1.5", 1.0, 'contype="0" conaffinity="0"'), False),  # visual only
        (("0.2 0.2 0.2", 0.0, ""), False),  # inside the shell
    ]
    for (size, offset, visual), warns in cases:
        xml = FIN.format(declaration=DECLARATION, size=size, offset=offset, visual=visual)
        model = mujoco.MjModel.from_xml_string(xml)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            hydro_plugin.check(model)
        found = [w for w in caught if "geom 'fin' of its rigid body reaches out" in str(w.message)]
        assert bool(found) == warns, (size, visual, [str(w.message) for w in caught])
        if warns:
            assert "fluid sphere 'finned'" in str(found[0].message)


LIMITED = """
<mujoco>
{declaration}  <worldbody>
    <body name="ball"><joint type="slide" axis="1 0 0" range="-1 1" limited="{limited}"/>
      <geom size="1" mass="1" contype="0" conaffinity="0"/><plugin instance="fluid"/>{ballast}
    </body>
  </worldbody>
</mujoco>
"""


def test_a_sphere_without_ballast_under_constraints_warns_that_they_act_softer() -> None:
    """MuJoCo sizes a constraint's softness from inverse weights set at compile time from the
    bodies' masses: without a ballast they miss the added mass, so a limit acts softer than on
    the sphere in the fluid. That is said; with a ballast, or with nothing to constrain, not."""
    added = 2.0 / 3.0 * np.pi
    ballast = (
        f'<body name="ball_added_mass" gravcomp="1"><inertial pos="0 0 0" mass="{added:.17g}" '
        'diaginertia="0 0 0"/><plugin instance="fluid"/></body>'
    )
    cases = (("true", "", True), ("true", ballast, False), ("false", "", False))
    for limited, extra, warns in cases:
        xml = LIMITED.format(declaration=DECLARATION, limited=limited, ballast=extra)
        model = mujoco.MjModel.from_xml_string(xml)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            hydro_plugin.check(model)
        found = [w for w in caught if "'ball' has no ballast: MuJoCo sizes" in str(w.message)]
        assert bool(found) == warns, (limited, bool(extra), [str(w.message) for w in caught])


def test_mujocos_own_fluid_model_switched_on_warns() -> None:
    """option density or viscosity above zero switches on MuJoCo's own (drag and lift) fluid
    model, which acts on every body with mass, internal masses included: a warning names the
    option; with both at zero (the default), none."""
    for density, viscosity, warned in ((0.0, 0.0, False), (1.0, 0.0, True), (0.0, 1e-3, True)):
        spec = builder.build_spec(builder.line())
        spec.option.density, spec.option.viscosity = density, viscosity
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            mujoco.MjData(spec.compile())
        texts = [str(w.message) for w in caught if "MuJoCo's own fluid model" in str(w.message)]
        assert bool(texts) == warned
        assert not warned or f"density = {density:g}" in texts[0]


@pytest.mark.parametrize("after", [True, False], ids=["after the fluid", "before it"])
def test_a_passive_plugin_after_the_fluids_is_refused_naming_it(after: bool) -> None:
    """MuJoCo runs passive plugins in instance order and the fluid's solve holds the passive
    forces summed before it, so another passive plugin must come first. No second passive
    plugin ships with MuJoCo, so the instance here is MuJoCo's pid (an actuator plugin) taken
    as passive; the fluid's own instance and the shipped pid as it is pass."""
    from hydro_plugin import support
    from hydro_plugin.declaration import ModelView

    pid = ('<plugin plugin="mujoco.pid"><instance name="pid"><config key="kp" value="1"/>'
           "</instance></plugin>")  # fmt: skip
    text = mjcf.path("line").read_text()
    fluid_start = text.index('<plugin plugin="coupled_spheres.fluid">')
    fluid_end = text.index("</plugin>", fluid_start) + len("</plugin>")
    at = fluid_end if after else fluid_start
    text = text[:at] + pid + text[at:]
    servo = '<plugin joint="x2" plugin="mujoco.pid" instance="pid"/>'  # (pid needs an actuator)
    at = text.index("</actuator>")
    model = mujoco.MjModel.from_xml_string(text[:at] + servo + text[at:])
    view = ModelView(model._address)
    assert support.unsupported_structure(model) is None  # pid is an actuator plugin
    passive = int(mujoco.mjtPluginCapabilityBit.mjPLUGIN_PASSIVE)
    message = support.passive_plugin_after(view, [passive] * model.nplugin)
    if after:
        assert message is not None and "'pid' comes after the fluid's 'fluid'" in message
    else:
        assert message is None


def test_a_flex_in_a_fluid_model_warns_naming_it() -> None:
    """A deformable object (a flex) has no fluid: it moves through the fluid as through empty
    space, which the model says at load."""
    text = mjcf.path("line").read_text()
    cloth = ('<body name="cloth" pos="0 0 5"><flexcomp name="cloth" type="grid" count="3 3 1" '
             'spacing="0.3 0.3 0.3" radius="0.05" dim="2" mass="0.1"><edge equality="true"/>'
             "</flexcomp></body>")  # fmt: skip
    at = text.index("</worldbody>")
    model = mujoco.MjModel.from_xml_string(text[:at] + cloth + text[at:])
    with pytest.warns(RuntimeWarning, match="flex 'cloth': the fluid is solved for the tagged"):
        mujoco.MjData(model)


@pytest.mark.parametrize(
    ("case", "warned"),
    [("untagged sphere", True), ("obstacle", True), ("visual", False), ("contacts off", False),
     ("internal mass", False)],
)  # fmt: skip
def test_a_colliding_geom_outside_the_fluid_warns_naming_it(case: str, warned: bool) -> None:
    """The flow is solved for the tagged spheres alone: a sphere whose body was not tagged (an
    easy slip) or a fixed obstacle in the tank is not in it, which the model says at load; a
    visual geom, contacts disabled, or a geom inside a shell (an internal mass) is not."""
    spec = builder.build_spec(builder.line())
    if case in ("untagged sphere", "visual", "contacts off"):
        stray = spec.worldbody.add_body(name="stray", pos=[0, 6, 0])
        stray.add_freejoint()
        bits = 0 if case == "visual" else 1
        stray.add_geom(name="extra", size=[1, 0, 0], contype=bits, conaffinity=bits)
    if case == "obstacle":
        spec.worldbody.add_geom(name="extra", type=mujoco.mjtGeom.mjGEOM_BOX, size=[1, 1, 1],
                                pos=[0, -6, 0])  # fmt: skip
    if case == "internal mass":
        spec.body("mass1").add_geom(name="extra", size=[0.3, 0, 0])  # inside sphere1
    if case == "contacts off":
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    model = spec.compile()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mujoco.MjData(model)
    found = [str(w.message) for w in caught if "collide but are not in the fluid" in str(w.message)]
    assert bool(found) == warned, [str(w.message) for w in caught]
    assert not warned or found[0].startswith("geom(s) 'extra' collide")
