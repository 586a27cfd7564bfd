"""The mechanism read out of a compiled ``mujoco.MjModel``: bodies, joints, spheres, actuators.

Only parameters are read (no MuJoCo dynamics is called); the fluid comes from the model's
declaration of the ``coupled_spheres.fluid`` plugin (``density``, ``variant``, ``bodymass`` and
the tagged bodies, see :mod:`mjcf.schema`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from comparisons.mechanism.fluid import VARIANTS, isolated_added_mass
from comparisons.mechanism.kinematics import check_overlap, quat_to_mat
from hydro_plugin import declaration
from hydro_plugin.engine import capi
from mjcf import schema

#: A prescribed joint: ``t -> (q(t), q'(t), q''(t))``, or an object with value/rate/accel.
Prescription = Callable[[float], tuple[float, float, float]]

_KINDS = {int(mujoco.mjtJoint.mjJNT_SLIDE): "slide", int(mujoco.mjtJoint.mjJNT_HINGE): "hinge"}
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_DSBL = mujoco.mjtDisableBit
_BIAS = (int(mujoco.mjtBias.mjBIAS_NONE), int(mujoco.mjtBias.mjBIAS_AFFINE))


@dataclass(frozen=True, eq=False)
class Joint:
    """A slide or hinge joint: coordinate ``q``, displacement/angle ``q - ref`` (MuJoCo's qpos0)."""

    name: str
    kind: str
    axis: np.ndarray  # unit, in the frame of the joint's body after the joints before it
    pos: np.ndarray  # hinge anchor, same frame
    ref: float
    stiffness: float
    springref: float
    damping: float
    armature: float


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid body: pose relative to its parent, then its joints in order; its inertia."""

    name: str
    parent: int  # index into Mechanism.bodies, -1 for the world
    pos: np.ndarray
    rot: np.ndarray  # 3x3 from body_quat
    joints: tuple[int, ...]  # indices into Mechanism.joints
    mass: float
    com: np.ndarray  # body_ipos
    inertia: np.ndarray  # 3x3 about the com, body frame (from body_inertia, body_iquat)
    weight: float = 1.0  # the fraction of m g that acts: 1 - body_gravcomp (MuJoCo's gravcomp)


@dataclass(frozen=True, eq=False)
class Sphere:
    """A fluid sphere: its body, its centre in the body frame (the sphere geom's pos), R."""

    name: str
    body: int
    centre: np.ndarray
    R: float


@dataclass(frozen=True, eq=False)
class Actuator:
    """``<general>`` on a joint: ``gear * (gain ctrl + b0 + b1 (gear q) + b2 (gear q'))``."""

    name: str
    joint: int
    gear: float
    gain: float
    bias: tuple[float, float, float]
    ctrlrange: tuple[float, float] | None
    forcerange: tuple[float, float] | None


@dataclass(frozen=True, eq=False)
class Mechanism:
    """A kinematic tree of rigid bodies with fluid spheres (see the package docstring)."""

    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    spheres: tuple[Sphere, ...]
    actuators: tuple[Actuator, ...]
    rho: float
    variant: str
    gravity: np.ndarray
    prescribed: Mapping[int, Prescription] = field(default_factory=dict)

    @property
    def free(self) -> tuple[int, ...]:
        """Indices of the integrated joints (model order, prescribed ones left out)."""
        return tuple(j for j in range(len(self.joints)) if j not in self.prescribed)

    @property
    def free_names(self) -> tuple[str, ...]:
        return tuple(self.joints[j].name for j in self.free)

    @classmethod
    def from_model(
        cls, model: mujoco.MjModel, prescribed: Mapping[str, object] | None = None
    ) -> Mechanism:
        """Read `model`; `prescribed` maps joint names to :data:`Prescription` s.

        Raises NotImplementedError naming an unsupported joint, body or actuator, and
        ValueError naming the bodies of spheres that overlap at ``qpos0``."""
        return _read(model, dict(prescribed or {}))


def _disabled(model: mujoco.MjModel, bit: mujoco.mjtDisableBit) -> bool:
    return bool(int(model.opt.disableflags) & int(bit))


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, index: int) -> str:
    return mujoco.mj_id2name(model, kind, index) or f"#{index}"


def _as_prescription(name: str, fn: object) -> Prescription:
    if all(hasattr(fn, a) for a in ("value", "rate", "accel")):
        return lambda t: (fn.value(t), fn.rate(t), fn.accel(t))  # type: ignore[attr-defined]
    if callable(fn):
        return fn  # type: ignore[return-value]
    raise TypeError(f"prescribed joint '{name}': expected t -> (q, q', q''), got {fn!r}")


def _check_unsupported(model: mujoco.MjModel) -> None:
    if model.neq:
        raise NotImplementedError(f"model has {model.neq} equality constraint(s); not modelled")
    for j in range(model.njnt):
        name = _name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if int(model.jnt_type[j]) not in _KINDS:
            kind = mujoco.mjtJoint(int(model.jnt_type[j])).name.removeprefix("mjJNT_").lower()
            raise NotImplementedError(
                f"joint '{name}' is a {kind} joint; the mechanism reference supports slide and "
                f"hinge joints"
            )
        dof = int(model.jnt_dofadr[j])
        if model.dof_frictionloss[dof] or np.any(model.dof_dampingpoly[dof]):
            raise NotImplementedError(f"joint '{name}': frictionloss/dampingpoly not modelled")
        if np.any(model.jnt_stiffnesspoly[j]) or model.jnt_actfrclimited[j]:
            raise NotImplementedError(f"joint '{name}': stiffnesspoly/actfrcrange not modelled")
    for b in range(1, model.nbody):
        if model.body_mocapid[b] >= 0:
            name = _name(model, mujoco.mjtObj.mjOBJ_BODY, b)
            raise NotImplementedError(f"body '{name}' is a mocap body; not modelled")
    through_actuators = model.ngravcomp and np.any(model.jnt_actgravcomp)
    if through_actuators and _disabled(model, _DSBL.mjDSBL_ACTUATION):
        raise NotImplementedError(
            "gravity compensation through actuators (actgravcomp) with actuation disabled: "
            "MuJoCo drops it on those joints only; not modelled"
        )
    if model.opt.density or model.opt.viscosity or np.any(model.opt.wind):
        raise NotImplementedError("MuJoCo's own fluid model (opt density/viscosity/wind) is set")


def _actuators(model: mujoco.MjModel) -> tuple[Actuator, ...]:
    out = []
    if _disabled(model, _DSBL.mjDSBL_ACTUATION):
        return ()
    for a in range(model.nu):
        name = _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        ok = (
            int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and int(model.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
            and int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(model.actuator_biastype[a]) in _BIAS
            and not model.actuator_damping[a]
            and not model.actuator_armature[a]
            and not np.any(model.actuator_dampingpoly[a])
        )
        if not ok:
            raise NotImplementedError(
                f"actuator '{name}': only <general> on a joint with fixed gain, none/affine bias "
                f"and no dynamics, damping or armature is modelled"
            )
        affine = int(model.actuator_biastype[a]) == _BIAS[1]
        bias = tuple(float(v) for v in model.actuator_biasprm[a, :3]) if affine else (0.0,) * 3
        ctrl = tuple(model.actuator_ctrlrange[a]) if model.actuator_ctrllimited[a] else None
        force = tuple(model.actuator_forcerange[a]) if model.actuator_forcelimited[a] else None
        out.append(
            Actuator(
                name=name,
                joint=int(model.actuator_trnid[a, 0]),
                gear=float(model.actuator_gear[a, 0]),
                gain=float(model.actuator_gainprm[a, 0]),
                bias=bias,  # type: ignore[arg-type]
                ctrlrange=ctrl,  # type: ignore[arg-type]
                forcerange=force,  # type: ignore[arg-type]
            )
        )
    return tuple(out)


def fluid_declaration(model: mujoco.MjModel) -> tuple[float, str, str, list[int]]:
    """``(rho, variant, bodymass, tagged bodies)`` of the model's one fluid plugin instance."""
    slot = declaration.plugin_slot()
    ours = [i for i in range(model.nplugin) if slot >= 0 and model.plugin[i] == slot]
    if len(ours) != 1:
        raise ValueError(f"model must declare one {schema.PLUGIN_NAME} instance, has {len(ours)}")
    inst = ours[0]

    def config(key: str, default: str) -> str:
        value = capi.plugin_config(model._address, inst, key)  # MuJoCo's mj_getPluginConfig
        return value.strip() if value and value.strip() else default

    rho = float(config(schema.DENSITY, "nan"))
    variant = config(schema.VARIANT, schema.DEFAULT_VARIANT)
    bodymass = config(schema.BODYMASS, schema.DEFAULT_BODYMASS)
    if not (math.isfinite(rho) and rho > 0) or variant not in VARIANTS:
        raise ValueError(f"fluid declaration: bad density {rho!r} or variant {variant!r}")
    if bodymass not in ("shell", "shell+added"):
        raise ValueError(f"fluid declaration: unknown bodymass convention {bodymass!r}")
    tagged = [int(b) for b in np.flatnonzero(model.body_plugin == inst)]
    return rho, variant, bodymass, tagged


def _fluid_bodies(
    model: mujoco.MjModel, rho: float, bodymass: str, tagged: list[int]
) -> tuple[list[Sphere], dict[int, float], set[int]]:
    """The spheres, and the physical mass of each tagged body: a sphere body's shell mass, zero
    for a *ballast* (a tagged body without geoms at its parent sphere's centre: the part of the
    isolated added mass MuJoCo carries, which ``A_0`` here carries in full; no inertia either)."""
    spheres, masses, ballasts = [], {}, set()
    for b in tagged:
        name = _name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        first, count = int(model.body_geomadr[b]), int(model.body_geomnum[b])
        if count == 0:
            if int(model.body_parentid[b]) not in tagged or model.body_jntnum[b]:
                raise ValueError(f"fluid ballast '{name}' must be welded to a fluid sphere body")
            masses[b] = 0.0
            ballasts.add(b)
            continue
        geoms = [g for g in range(first, first + count) if model.geom_type[g] == _SPHERE]
        if len(geoms) != 1:
            raise ValueError(f"fluid sphere '{name}' must hold one sphere geom, has {len(geoms)}")
        R = float(model.geom_size[geoms[0], 0])
        spheres.append(Sphere(name, b - 1, np.array(model.geom_pos[geoms[0]], dtype=float), R))
        legacy = bodymass == "shell+added"
        masses[b] = float(model.body_mass[b]) - (isolated_added_mass(rho, R) if legacy else 0.0)
    return spheres, masses, ballasts


def _read(model: mujoco.MjModel, prescribed: dict[str, object]) -> Mechanism:
    _check_unsupported(model)
    rho, variant, bodymass, tagged = fluid_declaration(model)
    springs = not _disabled(model, _DSBL.mjDSBL_SPRING)
    dampers = not _disabled(model, _DSBL.mjDSBL_DAMPER)
    joints = []
    for j in range(model.njnt):
        dof, adr = int(model.jnt_dofadr[j]), int(model.jnt_qposadr[j])
        joints.append(
            Joint(
                name=_name(model, mujoco.mjtObj.mjOBJ_JOINT, j),
                kind=_KINDS[int(model.jnt_type[j])],
                axis=np.array(model.jnt_axis[j], dtype=float),
                pos=np.array(model.jnt_pos[j], dtype=float),
                ref=float(model.qpos0[adr]),
                stiffness=float(model.jnt_stiffness[j]) if springs else 0.0,
                springref=float(model.qpos_spring[adr]),
                damping=float(model.dof_damping[dof]) if dampers else 0.0,
                armature=float(model.dof_armature[dof]),
            )
        )
    spheres, masses, ballasts = _fluid_bodies(model, rho, bodymass, tagged)
    bodies = []
    for b in range(1, model.nbody):
        adr, num = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        ri = quat_to_mat(model.body_iquat[b])
        inertia = ri @ np.diag(model.body_inertia[b]) @ ri.T
        bodies.append(
            Body(
                name=_name(model, mujoco.mjtObj.mjOBJ_BODY, b),
                parent=int(model.body_parentid[b]) - 1,
                pos=np.array(model.body_pos[b], dtype=float),
                rot=quat_to_mat(model.body_quat[b]),
                joints=tuple(range(adr, adr + num)) if num > 0 else (),
                mass=masses.get(b, float(model.body_mass[b])),
                com=np.array(model.body_ipos[b], dtype=float),
                inertia=0.0 * inertia if b in ballasts else inertia,
                weight=1.0 - float(model.body_gravcomp[b]) if model.ngravcomp else 1.0,
            )
        )
    names = [jt.name for jt in joints]
    for name in prescribed:
        if name not in names:
            raise ValueError(f"prescribed joint '{name}' is not a joint of the model {names}")
    gravity = np.zeros(3)
    if not _disabled(model, _DSBL.mjDSBL_GRAVITY):
        gravity = np.array(model.opt.gravity, dtype=float)
    mech = Mechanism(
        bodies=tuple(bodies),
        joints=tuple(joints),
        spheres=tuple(spheres),
        actuators=_actuators(model),
        rho=rho,
        variant=variant,
        gravity=gravity,
        prescribed={names.index(k): _as_prescription(k, v) for k, v in prescribed.items()},
    )
    check_overlap(mech, np.array([jt.ref for jt in joints]), "the model's reference pose qpos0")
    return mech
