"""The shipped MJCF files: generated from the builder, paper parameters, physical conventions."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

import hydro_plugin
import mjcf
from mjcf import builder, schema

# The paper's parameters (Figs. 2, 7-8, 10), typed here independently of the builder defaults.
PAPER = {
    "line": {"rho": 1.0, "R": 2.0, "m": 0.0, "mu": (5.0, 5.0), "centres": [(-4, 0), (4, 0)]},
    "line_compliant": {
        "rho": 1.0,
        "R": 2.0,
        "m": 0.0,
        "mu": (5.0, 5.0),
        "centres": [(-4, 0), (4, 0)],
    },
    "perpendicular": {
        "rho": 1.0,
        "R": 2.0,
        "m": 0.0,
        "mu": (20.0, 20.0),
        "centres": [(-4, 0), (4, 0)],
    },
    "planar": {"rho": 1.0, "R": 2.0, "m": 0.0, "mu": (5.0, 5.0), "centres": [(-4, -4), (4, 4)]},
}


@pytest.mark.parametrize("name", mjcf.MODEL_NAMES)
def test_shipped_xml_is_what_the_builder_writes(name: str) -> None:
    assert mjcf.path(name).read_text() == builder.to_xml(builder.PAPER_MODELS[name]())


@pytest.mark.parametrize("name", mjcf.MODEL_NAMES)
def test_paper_parameters_and_isolated_added_mass(name: str) -> None:
    model = mjcf.load(name)
    p = PAPER[name]
    fluid = hydro_plugin.read_fluid_model(model)
    assert fluid.rho == p["rho"] and fluid.variant == "paper"
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for i, sphere in enumerate(fluid.spheres):
        assert sphere.R == p["R"]
        # body mass = the shell mass (the paper's m = 0 written as MuJoCo's least mass), and
        # the ballast = (2/3) pi rho R^3, the d -> infinity limit of M_i - m_i (Eq. 3)
        assert model.body_mass[sphere.body] == max(p["m"], schema.MIN_SHELL_MASS)
        assert sphere.ballast == pytest.approx(
            2.0 / 3.0 * math.pi * p["rho"] * p["R"] ** 3, rel=1e-15
        )
        assert model.body_mass[model.body(f"mass{i + 1}").id] == p["mu"][i]
        np.testing.assert_allclose(data.xpos[sphere.body][:2], p["centres"][i])
    assert np.all(model.opt.gravity == 0)


@pytest.mark.parametrize("name", mjcf.MODEL_NAMES)
def test_sphere_joint_positions_are_world_coordinates(name: str) -> None:
    model = mjcf.load(name)
    data = mujoco.MjData(model)
    for axis in "xy":
        for i in (1, 2):
            joint = f"{axis}{i}"
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint) < 0:
                continue
            data.qpos[model.joint(joint).qposadr[0]] += 1.25
            mujoco.mj_kinematics(model, data)
            coordinate = data.xpos[model.body(f"sphere{i}").id]["xy".index(axis)]
            assert coordinate == pytest.approx(data.qpos[model.joint(joint).qposadr[0]])


def test_commanded_and_compliant_masses() -> None:
    line, compliant, perp = (
        mjcf.load("line"),
        mjcf.load("line_compliant"),
        mjcf.load("perpendicular"),
    )
    assert {line.actuator(a).name for a in range(line.nu)} == {"servo_xi1", "servo_xi2"}
    assert compliant.nu == 1 and compliant.actuator(0).name == "servo_xi1"
    assert compliant.joint("xi2").stiffness[0] == 45.0  # Figs. 4-5
    assert perp.joint("eta2").stiffness[0] == 30.0  # Fig. 7
    np.testing.assert_array_equal(perp.jnt_axis[perp.joint("eta1").id], [0, 1, 0])


@pytest.mark.parametrize("name", mjcf.MODEL_NAMES)
def test_internal_masses_stay_inside_their_sphere(name: str) -> None:
    model = mjcf.load(name)
    for i in (1, 2):
        sphere = model.body(f"sphere{i}").id
        R = model.geom_size[model.geom(f"shell{i}").id, 0]
        bead = model.geom_size[model.geom(f"bead{i}").id, 0]
        joint = next(
            j for j in range(model.njnt) if model.jnt_bodyid[j] == model.body(f"mass{i}").id
        )
        assert model.jnt_limited[joint]
        assert max(abs(model.jnt_range[joint])) + bead <= R
        assert model.body_parentid[model.body(f"mass{i}").id] == sphere
        # internal masses never collide; shells do, frictionless
        assert model.geom_contype[model.geom(f"bead{i}").id] == 0
        assert model.geom_conaffinity[model.geom(f"bead{i}").id] == 0
        assert model.geom_condim[model.geom(f"shell{i}").id] == 1


def test_builder_makes_variants_without_templating() -> None:
    config = builder.line(R=(1.5, 2.5), m=(1.0, 0.0), rho=2.0, mu=(3.0, 4.0))
    config = config.with_sphere(1, mass_mu=6.0)
    model = builder.build_model(config)
    fluid = hydro_plugin.read_fluid_model(model)
    assert fluid.rho == 2.0
    np.testing.assert_allclose(fluid.radii, [1.5, 2.5])
    assert fluid.spheres[0].shell_mass == pytest.approx(1.0)
    assert fluid.spheres[1].shell_mass == schema.MIN_SHELL_MASS  # m = 0: MuJoCo's least mass
    assert model.body_mass[model.body("mass2").id] == 6.0
    lamb = builder.build_model(builder.planar(variant="lamb"))
    assert hydro_plugin.read_fluid_model(lamb).variant == "lamb"


def test_servo_tracks_position_and_velocity() -> None:
    model = mjcf.load("line")
    act = model.actuator("servo_xi1").id
    kp, kv = model.actuator_gainprm[act, 0], -model.actuator_biasprm[act, 2]
    ctrl = builder.servo_ctrl(model, act, 0.3, 2.0)
    # force = kp (ctrl - q) - kv q' vanishes exactly on the commanded trajectory
    assert kp * (ctrl - 0.3) - kv * 2.0 == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("name", mjcf.MODEL_NAMES)
def test_shipped_files_declare_the_plugin_and_tag_the_spheres(name: str) -> None:
    """What MuJoCo alone sees: one instance of coupled_spheres.fluid, the two sphere bodies
    and their ballast bodies tagged with it and nothing else, its config stating rho, the variant
    and the mass convention."""
    model = mujoco.MjModel.from_xml_path(str(mjcf.path(name)))
    assert model.nplugin == 1
    tagged = [model.body(b).name for b in np.flatnonzero(model.body_plugin == 0)]
    assert tagged == ["sphere1", "sphere1_added_mass", "sphere2", "sphere2_added_mass"]
    root = ET.fromstring(mjcf.path(name).read_text())
    (plugin,) = root.find("extension").findall("plugin")
    assert plugin.get("plugin") == schema.PLUGIN_NAME
    config = {c.get("key"): c.get("value") for c in plugin.iter("config")}
    assert config == {"density": "1.0", "variant": "paper", "bodymass": "shell"}
    assert model.ntext == 0 and model.nnumeric == 0  # no old <custom> declaration left


def test_add_fluid_sphere_uses_the_specs_own_density() -> None:
    spec = builder.build_spec(builder.line(rho=2.5))
    body = builder.add_fluid_sphere(spec, "extra", R=1.2, position=(0.0, 9.0), m=0.4)
    assert body.mass == 0.4  # the shell's
    fluid = hydro_plugin.read_fluid_model(spec.compile())
    assert [s.name for s in fluid.spheres] == ["sphere1", "sphere2", "extra"]
    assert fluid.spheres[2].shell_mass == 0.4
    assert fluid.spheres[2].ballast == pytest.approx(2.0 / 3.0 * math.pi * 2.5 * 1.2**3, rel=1e-15)
