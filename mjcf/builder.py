"""Programmatic construction of the coupled-sphere MJCF models with `mujoco.MjSpec`.

The four XML files beside this module are written by :func:`write_all` from the paper's
parameters (``scripts/generate_mjcf.py``), so every derived number in them (inertias, servo
gains) is computed here, never typed.
A test checks that the committed files equal what this module builds.

MJCF convention for the fluid (names in :mod:`mjcf.schema`, read by :mod:`hydro_plugin`)
------------------------------------------------------------------------------------------
The fluid is an instance of the engine plugin ``coupled_spheres.fluid`` (config: density,
variant, bodymass); every fluid sphere body is tagged ``<plugin instance="fluid"/>``. Each tagged
body holds exactly one sphere geom centred on the body origin; its ``size`` is the sphere radius R
used both for contact and for the fluid. The body's mass is the shell mass m_i
(``bodymass="shell"``; a massless shell is written as :data:`MIN_SHELL_MASS`). Each sphere body
has a tagged child ``{sphere}_added_mass``, the ballast of :mod:`mjcf.schema`: a point mass
(2/3) pi rho R^3 at the centre, so that MuJoCo's own solves see the isolated added mass, with
``gravcomp="1"`` so that MuJoCo does not weigh it (the fluid's inertia has no weight). The
paper's spheres translate on slide joints; their internal masses are child bodies on slide
joints. A third sphere joins the fluid
by being such a body with the tag (:func:`add_fluid_sphere`); spheres may sit on any joint.

Joint naming: sphere i translates on ``x{i}`` (and ``y{i}``), its internal mass on ``xi{i}``
(along inertial x) or ``eta{i}`` (along inertial y). Slide joints carry ``ref`` equal to the
body's initial coordinate, so ``qpos`` of a sphere joint *is* the world coordinate of its centre.
A commanded mass is driven by the position servo ``servo_{joint}``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import mujoco

from mjcf.config import (
    DEFAULT_SERVO_OMEGA,
    DEFAULT_TIMESTEP,
    INTEGRATORS,
    MASS_RADIUS_FRACTION,
    SERVO_DAMPING_RATIO,
    InternalMassConfig,
    SphereConfig,
    SystemConfig,
    check_config,
    sphere_positions,
)
from mjcf.fluid import declare_fluid, fluid_density, remove_fluid, tag_fluid_sphere
from mjcf.paper import PAPER_MODELS, line, line_compliant, perpendicular, planar
from mjcf.schema import BALLAST_SUFFIX, MIN_SHELL_MASS
from mjcf.schema import isolated_added_mass as added_mass

_AXIS = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0)}


_MASS_JOINT = {"x": "xi", "y": "eta"}


def mass_joint_name(config: SystemConfig, index: int) -> str:
    """Joint name of sphere `index`'s internal mass (0-based index): 'xi1', 'eta2', ..."""
    return f"{_MASS_JOINT[config.spheres[index].mass.axis]}{index + 1}"


def build_spec(config: SystemConfig) -> mujoco.MjSpec:
    """The MjSpec of `config`: spheres, internal masses, servos, contact and fluid declaration."""
    check_config(config)
    spec = mujoco.MjSpec()
    spec.modelname = config.name
    spec.option.timestep = config.timestep
    spec.option.integrator = INTEGRATORS[config.integrator]
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.compiler.autolimits = True

    declare_fluid(spec, config.rho, config.variant)

    spec.visual.global_.offwidth = 960
    spec.visual.global_.offheight = 540
    spec.worldbody.add_light(pos=[0, 0, 30], dir=[0, 0, -1])
    extent = max(max(abs(c) for c in s.position) for s in config.spheres) + 3 * max(
        s.R for s in config.spheres
    )
    spec.worldbody.add_camera(name="top", pos=[0, 0, 2.2 * extent], quat=[1, 0, 0, 0])

    for i, s in enumerate(config.spheres, start=1):
        shell = max(s.m, MIN_SHELL_MASS)
        body = spec.worldbody.add_body(
            name=f"sphere{i}",
            pos=[s.position[0], s.position[1], 0.0],
            mass=shell,
            ipos=[0.0, 0.0, 0.0],  # an unset ipos makes MjSpec.to_xml drop the <inertial>
            inertia=[0.4 * shell * s.R**2] * 3,
            explicitinertial=True,
        )
        tag_fluid_sphere(body)
        add_ballast(body, config.rho, s.R)
        for axis in s.axes:
            coord = s.position[0] if axis == "x" else s.position[1]
            body.add_joint(
                name=f"{axis}{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_AXIS[axis], ref=coord
            )
        body.add_geom(
            name=f"shell{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[s.R, 0, 0],
            condim=1,
            rgba=[0.3, 0.5, 0.9, 0.35] if i % 2 else [0.9, 0.5, 0.3, 0.35],
        )
        _add_internal_mass(spec, body, config, i - 1, s.m + added_mass(config.rho, s.R))
    return spec


def _add_internal_mass(
    spec: mujoco.MjSpec, sphere: mujoco.MjsBody, config: SystemConfig, index: int, total: float
) -> None:
    s = config.spheres[index]
    mu = s.mass.mu
    r = MASS_RADIUS_FRACTION * s.R
    joint_name = mass_joint_name(config, index)
    body = sphere.add_body(
        name=f"mass{index + 1}",
        mass=mu,
        ipos=[0.0, 0.0, 0.0],
        inertia=[0.4 * mu * r**2] * 3,
        explicitinertial=True,
    )
    reach = s.R - r
    joint = body.add_joint(
        name=joint_name,
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=_AXIS[s.mass.axis],
        range=[-reach, reach],
    )
    body.add_geom(
        name=f"bead{index + 1}",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[r, 0, 0],
        contype=0,
        conaffinity=0,
        rgba=[0.1, 0.1, 0.1, 1],
    )
    if s.mass.commanded:
        # Reduced inertia of the mass against its own isolated sphere (shell and added mass
        # M = m + (2/3) pi rho R^3): mu M / (mu + M). omega is the configuration's physical
        # servo_omega, the same at every timestep (its stability: config.servo_stability_limit).
        m_eff = mu * total / (mu + total)
        omega = config.servo_omega
        kp = m_eff * omega**2
        kv = 2.0 * SERVO_DAMPING_RATIO * m_eff * omega
        act = spec.add_actuator(
            name=f"servo_{joint_name}", target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.set_to_position(kp=kp, kv=kv)
    else:
        joint.stiffness = [s.mass.k, 0.0, 0.0]  # MuJoCo 4: linear, then polynomial terms
        joint.damping = [s.mass.damping, 0.0, 0.0]


def add_ballast(body: mujoco.MjsBody, rho: float, R: float) -> mujoco.MjsBody:
    """Add to sphere `body` its ballast: a tagged point mass (2/3) pi rho R^3 at the centre (the
    body origin, where the builder puts the sphere geom), with no rotational inertia.

    The ballast is fluid inertia, which has no weight (the model has no buoyancy either), but
    MuJoCo weighs every body by its mass; ``gravcomp = 1`` makes MuJoCo's gravity compensation
    (a passive force m g upward at the body's centre of mass) cancel that weight exactly, so the
    motion under gravity does not depend on the ballast. The plugin refuses a ballast without it.
    """
    ballast = body.add_body(
        name=f"{body.name}{BALLAST_SUFFIX}",
        mass=added_mass(rho, R),
        ipos=[0.0, 0.0, 0.0],
        inertia=[0.0, 0.0, 0.0],
        explicitinertial=True,
        gravcomp=1.0,
    )
    tag_fluid_sphere(ballast)
    return ballast


def remove_ballasts(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """`spec` without the ballasts :func:`add_ballast` wrote (bodies named ``*_added_mass``): the
    same motion in exact arithmetic, but a light shell then loses accuracy in floating point
    (hydro_plugin.declaration warns; scripts/ballast_rounding.py)."""
    for body in list(spec.bodies):
        if body.name.endswith(BALLAST_SUFFIX):
            spec.delete(body)
    return spec


def add_rod(spec: mujoco.MjSpec, joint1: str, joint2: str, name: str = "rod") -> mujoco.MjsEquality:
    """Hold the distance between two spheres on parallel slide joints fixed: a rigid rod, as a
    fixed tendon q2 - q1 and a tendon equality at its initial length. MuJoCo's impedance 0.9999
    (solimp) leaves 1e-4 of the relative motion free; the time constant is 5 ms."""
    tendon = spec.add_tendon(name=name)
    tendon.wrap_joint(joint1, -1.0)
    tendon.wrap_joint(joint2, 1.0)
    return spec.add_equality(
        name=name, type=mujoco.mjtEq.mjEQ_TENDON, name1=name, data=[0.0] * 12,
        solref=[0.005, 1.0], solimp=[0.9999, 0.9999, 0.001, 0.5, 2.0],
    )  # fmt: skip


def add_fluid_sphere(
    spec: mujoco.MjSpec,
    name: str,
    R: float,
    position: tuple[float, float],
    m: float,
    axes: tuple[str, ...] = ("x", "y"),
) -> mujoco.MjsBody:
    """Add a sphere of shell mass m > 0, without internal mass, to a built `spec` and declare
    it to the fluid.

    It translates on slide joints ``{axis}_{name}`` and is tagged with the fluid instance. (What
    this does is the whole MJCF convention: a body of the shell's mass, a sphere geom of size R,
    the tag, and the ballast.)
    """
    rho = fluid_density(spec)
    if not m > 0:
        raise ValueError(f"sphere '{name}': shell mass m must be positive, got {m!r}")
    body = spec.worldbody.add_body(
        name=name,
        pos=[position[0], position[1], 0.0],
        mass=m,
        ipos=[0.0, 0.0, 0.0],
        inertia=[0.4 * m * R**2] * 3,
        explicitinertial=True,
    )
    for axis in axes:
        coord = position[0] if axis == "x" else position[1]
        body.add_joint(
            name=f"{axis}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_AXIS[axis], ref=coord
        )
    body.add_geom(name=f"shell_{name}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R, 0, 0], condim=1)
    tag_fluid_sphere(body)
    add_ballast(body, rho, R)
    return body


def build_model(config: SystemConfig) -> mujoco.MjModel:
    """Compile `config` to an MjModel (the fluid plugin must be registered: import hydro_plugin,
    or have the package installed, whose entry point registers it on ``import mujoco``)."""
    return build_spec(config).compile()


_HEADER = """
  Generated by scripts/generate_mjcf.py from mjcf/builder.py ({name}); do not edit by hand.
  The fluid is the MuJoCo engine plugin coupled_spheres.fluid (registered when the
  coupled-spheres package is installed): its instance declares density (rho), variant ("paper"
  or "lamb") and bodymass; each fluid-sphere body is tagged with the instance and its sphere
  geom's size is its radius R. Each sphere's body mass is its shell mass (bodymass="shell"; the
  paper's massless shells are written as 1e-09, since MuJoCo refuses moving bodies without mass).
  The tagged child body *_added_mass is ballast: a point mass (2/3) pi rho R^3 at the centre
  that lets MuJoCo see the isolated added mass; the plugin subtracts it from the fluid inertia it
  adds, and its gravcomp="1" cancels its weight, so the physics depends on rho and R alone.
"""


def to_xml(config: SystemConfig) -> str:
    """MJCF text of `config`, with inertias and servo gains at full double precision.

    ``MjSpec.to_xml`` rounds numbers to six significant digits, which would put the last digits
    of the inertias and servo gains off; the attributes derived here are written exactly.
    """
    return exact_xml(build_spec(config), _HEADER.format(name=config.name))


def exact_xml(spec: mujoco.MjSpec, header: str) -> str:
    """``spec.to_xml()`` with every body's mass and inertia and every general actuator's gains
    rewritten at full double precision, and `header` as the file's leading comment."""
    root = ET.fromstring(spec.to_xml())
    for element in root.iter("body"):
        body = spec.body(element.get("name"))
        inertial = element.find("inertial")
        inertial.set("mass", repr(float(body.mass)))
        inertial.set("diaginertia", " ".join(repr(float(v)) for v in body.inertia))
    for element in root.iter("general"):
        actuator = spec.actuator(element.get("name"))
        element.set("gainprm", repr(float(actuator.gainprm[0])))
        element.set("biasprm", " ".join(repr(float(v)) for v in actuator.biasprm[:3]))
    root.insert(0, ET.Comment(header))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def write_all(directory: Path | str) -> list[Path]:
    """Write the four paper models as ``<name>.xml`` into `directory`; returns the paths."""
    directory = Path(directory)
    paths = []
    for name, factory in PAPER_MODELS.items():
        path = directory / f"{name}.xml"
        path.write_text(to_xml(factory()))
        paths.append(path)
    return paths


def servo_ctrl(
    model: mujoco.MjModel,
    actuator: int,
    xi: float,
    xi_dot: float,
    gains: tuple[float, float] | None = None,
) -> float:
    """Control for position servo `actuator` to track xi(t) with velocity feed-forward.

    A MuJoCo position actuator applies kp (ctrl - q) - kv q'. Setting ctrl = xi + (kv / kp) xi'
    gives kp (xi - q) + kv (xi' - q'): the servo tracks position and velocity, and its error is
    set by the unmodelled acceleration only, about |xi''| / omega^2. `gains`: (kp, kv) read
    before (:func:`servo_gains`), for a caller that sets the control at every step.
    """
    kp, kv = servo_gains(model, actuator) if gains is None else gains
    return xi + kv / kp * xi_dot


def servo_gains(model: mujoco.MjModel, actuator: int) -> tuple[float, float]:
    """(kp, kv) of position servo `actuator`: its force is kp (ctrl - q) - kv q'."""
    return float(model.actuator_gainprm[actuator, 0]), -float(model.actuator_biasprm[actuator, 2])


__all__: Sequence[str] = (
    "DEFAULT_TIMESTEP",
    "INTEGRATORS",
    "MASS_RADIUS_FRACTION",
    "MIN_SHELL_MASS",
    "DEFAULT_SERVO_OMEGA",
    "SERVO_DAMPING_RATIO",
    "InternalMassConfig",
    "SphereConfig",
    "SystemConfig",
    "PAPER_MODELS",
    "build_spec",
    "build_model",
    "add_ballast",
    "remove_ballasts",
    "add_fluid_sphere",
    "add_rod",
    "declare_fluid",
    "remove_fluid",
    "tag_fluid_sphere",
    "fluid_density",
    "line",
    "line_compliant",
    "perpendicular",
    "planar",
    "write_all",
    "to_xml",
    "exact_xml",
    "servo_ctrl",
    "servo_gains",
    "mass_joint_name",
    "sphere_positions",
)
