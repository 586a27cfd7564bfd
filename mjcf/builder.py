"""Programmatic construction of the coupled-sphere MJCF models with `mujoco.MjSpec`.

The four XML files beside this module are written by :func:`write_all` from the paper's
parameters (``scripts/generate_mjcf.py``), so every derived number in them (the isolated added
mass in each sphere's body mass, the servo gains) is computed here from rho and R, never typed.
A test checks that the committed files equal what this module builds.

MJCF convention for the fluid (names in :mod:`mjcf.schema`, read by :mod:`hydro_plugin`)
------------------------------------------------------------------------------------------
The fluid is an instance of the engine plugin ``coupled_spheres.fluid`` (config: density,
variant, bodymass); every fluid sphere body is tagged ``<plugin instance="fluid"/>``. Each tagged
body holds exactly one sphere geom centred on the body origin; its ``size`` is the sphere radius R
used both for contact and for the fluid. The body's mass is the shell mass m_i plus the isolated
added mass (2/3) pi rho R^3 (``bodymass="shell+added"``). A sphere translates on slide joints (or
a free joint); its internal mass is a child body on a slide joint. A third sphere joins the fluid
by being such a body with the tag (:func:`add_fluid_sphere`).

Joint naming: sphere i translates on ``x{i}`` (and ``y{i}``), its internal mass on ``xi{i}``
(along inertial x) or ``eta{i}`` (along inertial y). Slide joints carry ``ref`` equal to the
body's initial coordinate, so ``qpos`` of a sphere joint *is* the world coordinate of its centre.
A commanded mass is driven by the position servo ``servo_{joint}``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from mjcf import schema
from mjcf.schema import VARIANTS
from mjcf.schema import isolated_added_mass as added_mass

#: Fraction of the sphere radius taken by the (visual) internal mass; the mass's joint range
#: keeps it inside its sphere: |xi| <= (1 - MASS_RADIUS_FRACTION) * R.
MASS_RADIUS_FRACTION = 0.15

#: Natural frequency of the commanded-mass position servo, as a multiple of 1 / timestep, and its
#: damping ratio. With velocity feed-forward (see :func:`servo_ctrl`) the tracking error is about
#: |xi''| / omega^2, so a smaller timestep stiffens the servo with it (omega h stays 0.25).
SERVO_OMEGA_TIMES_TIMESTEP = 0.25
SERVO_DAMPING_RATIO = 1.0

#: Default timestep. At 5e-4 the Fig. 2 position error over 60 s is 6.5e-6 with Euler (first
#: order) and 8.6e-6 with RK4 (servo-limited), far inside 2e-4 (tests/test_agreement.py).
DEFAULT_TIMESTEP = 5e-4
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4}


@dataclass(frozen=True)
class InternalMassConfig:
    """An internal mass mu on a slider along an inertial axis ("x" for xi, "y" for eta)."""

    mu: float
    axis: str = "x"
    commanded: bool = True
    k: float = 0.0  # spring stiffness of a compliant mass (joint stiffness), Eq. 7
    damping: float = 0.0  # viscous damping of a compliant mass (joint damping)


@dataclass(frozen=True)
class SphereConfig:
    """One fluid sphere: radius R, shell mass m, initial centre, translation axes, internal mass."""

    R: float
    m: float
    position: tuple[float, float]
    mass: InternalMassConfig
    axes: tuple[str, ...] = ("x",)


@dataclass(frozen=True)
class SystemConfig:
    """A whole model: fluid density and coefficient variant, spheres, numerics."""

    name: str
    rho: float
    spheres: tuple[SphereConfig, ...]
    variant: str = "paper"
    timestep: float = DEFAULT_TIMESTEP
    integrator: str = "euler"
    servo_omega: float | None = None  # rad/s; None: SERVO_OMEGA_TIMES_TIMESTEP / timestep

    @property
    def servo_frequency(self) -> float:
        """Natural frequency of the commanded-mass servos (rad/s)."""
        if self.servo_omega is not None:
            return self.servo_omega
        return SERVO_OMEGA_TIMES_TIMESTEP / self.timestep

    def with_sphere(self, index: int, **changes: object) -> SystemConfig:
        """A copy with sphere `index` changed (fields of SphereConfig or, prefixed, of its mass).

        ``with_sphere(1, R=1.5, mass_k=30)`` sets sphere 2's radius and its mass's stiffness.
        """
        sphere = self.spheres[index]
        mass_changes = {k[5:]: v for k, v in changes.items() if k.startswith("mass_")}
        sphere_changes = {k: v for k, v in changes.items() if not k.startswith("mass_")}
        sphere = replace(sphere, mass=replace(sphere.mass, **mass_changes), **sphere_changes)
        spheres = list(self.spheres)
        spheres[index] = sphere
        return replace(self, spheres=tuple(spheres))


def _check(config: SystemConfig) -> None:
    if not (math.isfinite(config.rho) and config.rho > 0):
        raise ValueError(f"{config.name}: fluid density rho must be positive, got {config.rho!r}")
    if config.variant not in VARIANTS:
        raise ValueError(f"{config.name}: unknown variant {config.variant!r}; expected {VARIANTS}")
    if config.integrator not in INTEGRATORS:
        raise ValueError(
            f"{config.name}: integrator {config.integrator!r} is not supported by the fluid "
            f"plugin; expected one of {sorted(INTEGRATORS)}"
        )
    if not config.timestep > 0:
        raise ValueError(f"{config.name}: timestep must be positive, got {config.timestep!r}")
    if not config.servo_frequency > 0:
        raise ValueError(f"{config.name}: servo frequency must be positive")
    for i, s in enumerate(config.spheres, start=1):
        where = f"{config.name}: sphere{i}"
        if not (math.isfinite(s.R) and s.R > 0):
            raise ValueError(f"{where}: radius R must be positive, got {s.R!r}")
        if not s.m >= 0:
            raise ValueError(f"{where}: shell mass m must be >= 0, got {s.m!r}")
        if not s.mass.mu > 0:
            raise ValueError(f"{where}: internal mass mu must be positive, got {s.mass.mu!r}")
        if s.mass.axis not in ("x", "y"):
            raise ValueError(f"{where}: internal-mass axis must be 'x' or 'y', got {s.mass.axis!r}")
        if s.mass.k < 0 or s.mass.damping < 0:
            raise ValueError(f"{where}: spring stiffness and damping must be >= 0")
        if not s.axes or any(a not in ("x", "y") for a in s.axes):
            raise ValueError(f"{where}: translation axes must be a non-empty subset of ('x', 'y')")
    for i, a in enumerate(config.spheres):
        for j in range(i + 1, len(config.spheres)):
            b = config.spheres[j]
            dist = math.dist(a.position, b.position)
            if dist <= a.R + b.R:
                raise ValueError(
                    f"{config.name}: sphere{i + 1} and sphere{j + 1} overlap at start "
                    f"(distance {dist:g} <= R{i + 1} + R{j + 1} = {a.R + b.R:g})"
                )


_AXIS = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0)}


def declare_fluid(
    spec: mujoco.MjSpec,
    rho: float,
    variant: str = schema.DEFAULT_VARIANT,
    instance: str = schema.INSTANCE_NAME,
) -> mujoco.MjsPlugin:
    """Declare the fluid in `spec`: an instance of the plugin with density, variant, bodymass."""
    spec.activate_plugin(schema.PLUGIN_NAME)
    plugin = spec.add_plugin(name=instance, plugin_name=schema.PLUGIN_NAME, active=True)
    plugin.config = {
        schema.DENSITY: repr(float(rho)),
        schema.VARIANT: variant,
        schema.BODYMASS: schema.DEFAULT_BODYMASS,
    }
    return plugin


def tag_fluid_sphere(body: mujoco.MjsBody, instance: str = schema.INSTANCE_NAME) -> None:
    """Make `body` a sphere of fluid `instance` (``<plugin instance="..."/>`` in MJCF)."""
    body.plugin.name = instance
    body.plugin.plugin_name = schema.PLUGIN_NAME
    body.plugin.active = True


def fluid_density(spec: mujoco.MjSpec, instance: str = schema.INSTANCE_NAME) -> float:
    """The density declared by fluid `instance` of `spec`."""
    for plugin in spec.plugins:
        if plugin.name == instance and plugin.plugin_name == schema.PLUGIN_NAME:
            return float(plugin.config[schema.DENSITY])
    raise ValueError(f"spec declares no fluid instance {instance!r}")


_MASS_JOINT = {"x": "xi", "y": "eta"}


def mass_joint_name(config: SystemConfig, index: int) -> str:
    """Joint name of sphere `index`'s internal mass (0-based index): 'xi1', 'eta2', ..."""
    return f"{_MASS_JOINT[config.spheres[index].mass.axis]}{index + 1}"


def build_spec(config: SystemConfig) -> mujoco.MjSpec:
    """The MjSpec of `config`: spheres, internal masses, servos, contact and fluid declaration."""
    _check(config)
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
        total = s.m + added_mass(config.rho, s.R)
        body = spec.worldbody.add_body(
            name=f"sphere{i}",
            pos=[s.position[0], s.position[1], 0.0],
            mass=total,
            ipos=[0.0, 0.0, 0.0],  # an unset ipos makes MjSpec.to_xml drop the <inertial>
            inertia=[0.4 * total * s.R**2] * 3,
            explicitinertial=True,
        )
        tag_fluid_sphere(body)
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
        _add_internal_mass(spec, body, config, i - 1, total)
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
        # Reduced inertia of the mass against its own sphere, mu M / (mu + M).
        m_eff = mu * total / (mu + total)
        omega = config.servo_frequency
        kp = m_eff * omega**2
        kv = 2.0 * SERVO_DAMPING_RATIO * m_eff * omega
        act = spec.add_actuator(
            name=f"servo_{joint_name}", target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.set_to_position(kp=kp, kv=kv)
    else:
        joint.stiffness = [s.mass.k, 0.0, 0.0]  # MuJoCo 4: linear, then polynomial terms
        joint.damping = [s.mass.damping, 0.0, 0.0]


# --------------------------------------------------------------------------- the paper's models


def _pair(
    R: tuple[float, float],
    m: tuple[float, float],
    positions: tuple[tuple[float, float], tuple[float, float]],
    masses: tuple[InternalMassConfig, InternalMassConfig],
    axes: tuple[str, ...],
) -> tuple[SphereConfig, SphereConfig]:
    return tuple(
        SphereConfig(R=R[i], m=m[i], position=positions[i], mass=masses[i], axes=axes)
        for i in range(2)
    )  # type: ignore[return-value]


def line(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (5.0, 5.0),
    x0: tuple[float, float] = (-4.0, 4.0),
    **numerics: object,
) -> SystemConfig:
    """Sec. II.B, Fig. 2: two spheres on the x axis, both internal masses xi1, xi2 commanded."""
    masses = (InternalMassConfig(mu[0]), InternalMassConfig(mu[1]))
    spheres = _pair(R, m, ((x0[0], 0.0), (x0[1], 0.0)), masses, ("x",))
    return SystemConfig(name="line", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


def line_compliant(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (5.0, 5.0),
    k: float = 45.0,
    damping: float = 0.0,
    x0: tuple[float, float] = (-4.0, 4.0),
    **numerics: object,
) -> SystemConfig:
    """Sec. II.C, Figs. 3-5: xi1 commanded, xi2 held by a spring of stiffness k (Eq. 7)."""
    masses = (
        InternalMassConfig(mu[0]),
        InternalMassConfig(mu[1], commanded=False, k=k, damping=damping),
    )
    spheres = _pair(R, m, ((x0[0], 0.0), (x0[1], 0.0)), masses, ("x",))
    return SystemConfig(name="line_compliant", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


def perpendicular(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (20.0, 20.0),
    k: float = 30.0,
    damping: float = 0.0,
    positions: tuple[tuple[float, float], tuple[float, float]] = ((-4.0, 0.0), (4.0, 0.0)),
    **numerics: object,
) -> SystemConfig:
    """Sec. III.A, Figs. 7-8: spheres free in the plane, eta1 commanded and eta2 on a spring."""
    masses = (
        InternalMassConfig(mu[0], axis="y"),
        InternalMassConfig(mu[1], axis="y", commanded=False, k=k, damping=damping),
    )
    spheres = _pair(R, m, positions, masses, ("x", "y"))
    return SystemConfig(name="perpendicular", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


def planar(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (5.0, 5.0),
    positions: tuple[tuple[float, float], tuple[float, float]] = ((-4.0, -4.0), (4.0, 4.0)),
    **numerics: object,
) -> SystemConfig:
    """Sec. III.B, Fig. 10: spheres free in the plane, both masses commanded along inertial x."""
    masses = (InternalMassConfig(mu[0]), InternalMassConfig(mu[1]))
    spheres = _pair(R, m, positions, masses, ("x", "y"))
    return SystemConfig(name="planar", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


#: The paper's four configurations, by model name.
PAPER_MODELS = {
    "line": line,
    "line_compliant": line_compliant,
    "perpendicular": perpendicular,
    "planar": planar,
}


def add_fluid_sphere(
    spec: mujoco.MjSpec,
    name: str,
    R: float,
    position: tuple[float, float],
    m: float = 0.0,
    axes: tuple[str, ...] = ("x", "y"),
) -> mujoco.MjsBody:
    """Add a sphere without internal mass to a built `spec` and declare it to the fluid.

    Its body mass is m + (2/3) pi rho R^3 with the spec's own fluid density; it translates on
    slide joints ``{axis}_{name}`` and is tagged with the fluid instance. (What this does is the
    whole MJCF convention: a body, a sphere geom of size R, the mass, the tag.)
    """
    rho = fluid_density(spec)
    total = m + added_mass(rho, R)
    body = spec.worldbody.add_body(
        name=name,
        pos=[position[0], position[1], 0.0],
        mass=total,
        ipos=[0.0, 0.0, 0.0],
        inertia=[0.4 * total * R**2] * 3,
        explicitinertial=True,
    )
    for axis in axes:
        coord = position[0] if axis == "x" else position[1]
        body.add_joint(
            name=f"{axis}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_AXIS[axis], ref=coord
        )
    body.add_geom(name=f"shell_{name}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R, 0, 0], condim=1)
    tag_fluid_sphere(body)
    return body


def remove_fluid(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """`spec` without its fluid: the plugin instances and body tags removed, masses kept.

    What remains is the same mechanism in vacuum (its bodies still carry the isolated added
    masses): the baseline against which the fluid's cost and effect are measured."""
    for body in spec.bodies:
        if body.plugin.active and body.plugin.plugin_name in ("", schema.PLUGIN_NAME):
            body.plugin.active = False
            body.plugin.name = ""
            body.plugin.plugin_name = ""
    for plugin in list(spec.plugins):
        if plugin.plugin_name == schema.PLUGIN_NAME:
            spec.delete(plugin)
    return spec


def build_model(config: SystemConfig) -> mujoco.MjModel:
    """Compile `config` to an MjModel (the fluid plugin must be registered: import hydro_plugin,
    or have the package installed, whose entry point registers it on ``import mujoco``)."""
    return build_spec(config).compile()


_HEADER = """
  Generated by scripts/generate_mjcf.py from mjcf/builder.py ({name}); do not edit by hand.
  The fluid is the MuJoCo engine plugin coupled_spheres.fluid (registered when the
  coupled-spheres package is installed): its instance declares density (rho), variant ("paper"
  or "lamb") and bodymass; each fluid-sphere body is tagged with the instance and its sphere
  geom's size is its radius R. Each sphere's body mass is its shell mass plus the isolated added
  mass (2/3) pi rho R^3 (bodymass="shell+added").
"""


def to_xml(config: SystemConfig) -> str:
    """MJCF text of `config`, with inertias and servo gains at full double precision.

    ``MjSpec.to_xml`` rounds numbers to six significant digits, which would put the body mass a
    few parts per million off (2/3) pi rho R^3; the attributes derived here are rewritten exactly.
    """
    spec = build_spec(config)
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
    root.insert(0, ET.Comment(_HEADER.format(name=config.name)))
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


def servo_ctrl(model: mujoco.MjModel, actuator: int, xi: float, xi_dot: float) -> float:
    """Control for position servo `actuator` to track xi(t) with velocity feed-forward.

    A MuJoCo position actuator applies kp (ctrl - q) - kv q'. Setting ctrl = xi + (kv / kp) xi'
    gives kp (xi - q) + kv (xi' - q'): the servo tracks position and velocity, and its error is
    set by the unmodelled acceleration only, about |xi''| / omega^2.
    """
    kp = model.actuator_gainprm[actuator, 0]
    kv = -model.actuator_biasprm[actuator, 2]
    return xi + kv / kp * xi_dot


def sphere_positions(config: SystemConfig) -> np.ndarray:
    """Initial sphere centres of `config`, shape (n, 2)."""
    return np.array([s.position for s in config.spheres], dtype=float)


__all__: Sequence[str] = (
    "InternalMassConfig",
    "SphereConfig",
    "SystemConfig",
    "PAPER_MODELS",
    "build_spec",
    "build_model",
    "add_fluid_sphere",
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
    "servo_ctrl",
    "mass_joint_name",
    "sphere_positions",
)
