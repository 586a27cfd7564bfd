"""Bad input gets a clear error that names the body, joint or field; nothing fails silently."""

from __future__ import annotations

import math

import mujoco
import pytest

import hydro_plugin
import mjcf
from comparisons.mujoco_rollout import rollout
from comparisons.paper_inputs import fig2_inputs
from hydro_plugin.state import set_zero_sphere_momenta
from mjcf import builder


def spec_of(name: str = "line") -> mujoco.MjSpec:
    return builder.build_spec(builder.PAPER_MODELS[name]())


def compile_(spec: mujoco.MjSpec) -> mujoco.MjModel:
    with hydro_plugin.suspended():
        return spec.compile()


def test_missing_density() -> None:
    spec = spec_of()
    spec.delete(spec.numeric("hydro/density"))
    with pytest.raises(ValueError, match="hydro/density"):
        hydro_plugin.install(compile_(spec))


@pytest.mark.parametrize("rho", [0.0, -1.0, math.nan])
def test_non_positive_density(rho: float) -> None:
    model = mjcf.load("line")
    model.numeric_data[model.numeric("hydro/density").id] = rho
    with pytest.raises(ValueError, match="hydro/density"):
        hydro_plugin.install(model)
    with pytest.raises(ValueError, match="rho"):
        builder.build_spec(builder.line(rho=rho))


def test_unknown_variant() -> None:
    spec = spec_of()
    spec.text("hydro/variant").data = "milne-thomson"
    with pytest.raises(ValueError, match="hydro/variant"):
        hydro_plugin.install(compile_(spec))


def test_missing_sphere_list_and_unknown_body() -> None:
    spec = spec_of()
    spec.text("hydro/spheres").data = "sphere1 ghost"
    with pytest.raises(ValueError, match="'ghost'"):
        hydro_plugin.install(compile_(spec))
    spec.delete(spec.text("hydro/spheres"))
    with pytest.raises(ValueError, match="hydro/spheres"):
        hydro_plugin.install(compile_(spec))


def test_missing_radius_names_the_body() -> None:
    spec = spec_of()
    spec.delete(spec.geom("shell2"))
    with pytest.raises(ValueError, match="'sphere2'.*sphere geom"):
        hydro_plugin.install(compile_(spec))


@pytest.mark.parametrize("R", [0.0, -2.0])
def test_non_positive_radius(R: float) -> None:
    model = mjcf.load("line")
    model.geom_size[model.geom("shell1").id, 0] = R
    with pytest.raises(ValueError, match="'sphere1'.*radius"):
        hydro_plugin.install(model)
    with pytest.raises(ValueError, match="sphere1: radius"):
        builder.build_spec(builder.line(R=(R, 2.0)))


def test_body_mass_must_hold_the_isolated_added_mass() -> None:
    model = mjcf.load("line")
    model.body_mass[model.body("sphere2").id] = 1.0  # below (2/3) pi rho R^3 = 16.76
    with pytest.raises(ValueError, match="'sphere2'.*added mass"):
        hydro_plugin.install(model)


def test_sphere_without_translational_joint() -> None:
    spec = spec_of()
    spec.delete(spec.joint("x2"))
    spec.delete(spec.actuator("servo_xi2"))
    spec.delete(spec.joint("xi2"))
    with pytest.raises(ValueError, match="'sphere2' has no translational joint"):
        hydro_plugin.install(compile_(spec))


def test_sphere_on_a_rotating_joint() -> None:
    spec = spec_of()
    spec.joint("x1").type = mujoco.mjtJoint.mjJNT_HINGE
    with pytest.raises(ValueError, match="'sphere1' moves on joint 'x1'"):
        hydro_plugin.install(compile_(spec))


def test_spheres_that_start_overlapping() -> None:
    with pytest.raises(ValueError, match="sphere1 and sphere2 overlap"):
        builder.build_spec(builder.line(x0=(-1.0, 1.0)))
    model = mjcf.load("line")
    model.body_pos[model.body("sphere2").id, 0] = -2.5
    with pytest.raises(ValueError, match="'sphere1' and 'sphere2' overlap"):
        hydro_plugin.install(model)
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qpos[model.joint("x2").qposadr[0]] = -1.0
    with pytest.raises(ValueError, match="overlap"):
        set_zero_sphere_momenta(model, data)


#: what a step-time error raises: the Python callback's own exception, or MuJoCo's FatalError
#: carrying the compiled callback's message (it reports through mju_error).
STEP_ERROR = {"python": FloatingPointError, "compiled": mujoco.FatalError}
IMPLEMENTATIONS = ["python", pytest.param("compiled", marks=pytest.mark.compiled)]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_non_finite_state_during_a_run_names_the_joint(implementation: str) -> None:
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    with hydro_plugin.installed(model, implementation):
        mujoco.mj_step(model, data)
        data.qvel[model.joint("xi2").dofadr[0]] = math.nan
        # MuJoCo itself checks the state first: it warns and resets, it does not go on silently
        mujoco.mj_step(model, data)
        assert data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1
        # with MuJoCo's auto-reset off, the plugin is the one that stops and names the joint
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        data.qvel[model.joint("xi2").dofadr[0]] = math.nan
        with pytest.raises(STEP_ERROR[implementation], match="qvel of joint 'xi2'"):
            mujoco.mj_step(model, data)


def test_rollout_stops_on_a_mujoco_warning() -> None:
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qvel[model.joint("x1").dofadr[0]] = 1e11  # above mjMAXVAL: MuJoCo flags a bad velocity
    with pytest.raises(RuntimeError, match="mjWARN_BADQVEL"):
        rollout(model, {}, 0.01, data=data)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_non_finite_input_is_caught_in_a_rollout(implementation: str) -> None:
    class Broken:
        def value(self, t: float) -> float:
            return math.nan if t > 0.01 else 0.0

        def rate(self, t: float) -> float:
            return 0.0

        def accel(self, t: float) -> float:
            return 0.0

    model = mjcf.load("line")
    inputs = {"xi1": Broken(), "xi2": fig2_inputs()["xi2"]}
    with pytest.raises(STEP_ERROR[implementation], match="ctrl of actuator 'servo_xi1'"):
        rollout(model, inputs, 0.1, implementation=implementation)


def test_rollout_input_for_an_unknown_or_passive_joint() -> None:
    with pytest.raises(KeyError, match="'xi9'"):
        rollout(mjcf.load("line"), {"xi9": fig2_inputs()["xi1"]}, 0.01)
    with pytest.raises(KeyError, match="'xi2' has no servo"):
        rollout(mjcf.load("line_compliant"), {"xi2": fig2_inputs()["xi1"]}, 0.01)
