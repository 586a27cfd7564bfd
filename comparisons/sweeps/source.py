"""The ``mjcf`` scenario's model: any MJCF file with the fluid, swept over its drive's input.

Scenario ``mjcf`` (:data:`MJCF_PARAMETERS`): the model is a file, any mechanism the fluid plugin
integrates (spheres on slide, hinge, ball or free joints, nested chains, welded to other bodies
or fixed to the world). Its commanded joint ``drive`` (a slide or hinge with a position servo,
:func:`comparisons.mujoco_rollout.servo_for_joint`) follows ``A cos(omega t)``; the grid
parameters are ``omega`` and ``amplitude`` (A). The sweep's :class:`~.grid.Numerics` set the
timestep and the integrator (the file's own are replaced). Every point starts from the project's
initial state (:func:`comparisons.mujoco_rollout.initial_state`: zero generalized momentum along
every dof that moves a sphere centre). The measured separation is the centre distance of the
fluid spheres ``pair`` (body names; default the first two the fluid declares), computed from
each step's qpos by MuJoCo's kinematics, so quaternion coordinates (nq != nv) are handled.

What is wrong with the model itself is reported by :meth:`ModelFile.check` before any point
runs, naming the body, joint or field: the fluid declaration (a tagged body without a sphere
geom, ...), two spheres overlapping at the start, a drive that is missing, not a slide or hinge,
or has no servo, a pair name that is not a fluid sphere.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import hydro_plugin
from comparisons.mujoco_rollout import servo_for_joint
from hydro_plugin.declaration import DeclarationError, FluidModel
from hydro_plugin.support import SUPPORTED_INTEGRATORS
from mjcf import builder

#: Integrators a sweep may name: every one the fluid plugin supports (line_hold's builder
#: models take only mjcf.builder.INTEGRATORS; its other points are refused with its reason).
PLUGIN_INTEGRATORS: dict[str, mujoco.mjtIntegrator] = {
    name.lower(): mujoco.mjtIntegrator(code) for code, name in SUPPORTED_INTEGRATORS.items()
}

#: The mjcf scenario's grid parameters and their defaults (the drive's input A cos(omega t)).
MJCF_PARAMETERS: dict[str, float] = {"omega": 3.2, "amplitude": 1.0}

_SCALAR = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))


@dataclass(frozen=True)
class ModelFile:
    """An MJCF file swept by the ``mjcf`` scenario: its commanded joint `drive` and the pair of
    fluid sphere bodies whose separation is measured (None: the first two declared)."""

    path: str
    drive: str = "xi1"
    pair: tuple[str, str] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", str(Path(self.path).resolve()))
        if self.pair is not None:
            pair = tuple(str(n) for n in self.pair)
            if len(pair) != 2 or pair[0] == pair[1]:
                raise ValueError(f"pair must name two different fluid spheres, got {self.pair!r}")
            object.__setattr__(self, "pair", pair)

    def identity(self) -> dict[str, object]:
        """What makes this model part of a sweep's identity: its path, content and choices."""
        try:
            digest = hashlib.sha256(Path(self.path).read_bytes()).hexdigest()
        except OSError as exc:
            raise ValueError(f"cannot read model file {self.path}: {exc}") from exc
        pair = list(self.pair) if self.pair is not None else None
        return {"path": self.path, "sha256": digest, "drive": self.drive, "pair": pair}

    def key(self) -> tuple:
        """:meth:`identity` as a hashable key (its pair a tuple)."""
        items = sorted(self.identity().items())
        return tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in items)

    def load(self, timestep: float, integrator: str) -> mujoco.MjModel:
        """The compiled model with the sweep's `timestep` and `integrator` (files in older
        forms are converted by :func:`hydro_plugin.load_model`)."""
        if not Path(self.path).is_file():
            raise ValueError(f"model file {self.path} does not exist")
        model = hydro_plugin.load_model(self.path)
        model.opt.timestep = timestep
        model.opt.integrator = PLUGIN_INTEGRATORS[integrator]
        return model

    def check(self, model: mujoco.MjModel) -> tuple[FluidModel, tuple[int, int]]:
        """The model's fluid and the pair's sphere indices, after every model-level check
        (raises DeclarationError, KeyError or ValueError naming the body or joint)."""
        fluid = hydro_plugin.check(model)  # declaration, integrator, overlap at qpos0
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, self.drive)
        if jid < 0:
            raise KeyError(f"model {self.path} has no joint '{self.drive}' (the drive)")
        if int(model.jnt_type[jid]) not in _SCALAR:
            raise ValueError(f"the drive '{self.drive}' must be a slide or hinge joint")
        servo_for_joint(model, self.drive)
        return fluid, self.pair_indices(fluid)

    def pair_indices(self, fluid: FluidModel) -> tuple[int, int]:
        """Indices into ``fluid.spheres`` of the measured pair."""
        names = [s.name for s in fluid.spheres]
        if self.pair is None:
            if len(names) < 2:
                raise DeclarationError(
                    f"the fluid declares {len(names)} sphere(s) ({names}); a separation needs two"
                )
            return 0, 1
        missing = [n for n in self.pair if n not in names]
        if missing:
            raise DeclarationError(
                f"pair body '{missing[0]}' is not a fluid sphere; the fluid spheres are {names}"
            )
        return names.index(self.pair[0]), names.index(self.pair[1])

    def limits(self) -> DriveLimits:
        """What bounds the drive's input: its joint range and its servo's control range.
        Compiled once per file version."""
        stat = Path(self.path).stat()
        key = (self.path, self.drive, stat.st_mtime_ns, stat.st_size)
        if key not in _LIMITS:
            model = self.load(1e-3, "euler")
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, self.drive)
            reach = math.inf
            if jid >= 0 and model.jnt_limited[jid]:
                lo, hi = model.jnt_range[jid]
                reach = float(min(-lo, hi))
            ctrl, ratio, servo, forced = (-math.inf, math.inf), 0.0, "", False
            try:
                a = servo_for_joint(model, self.drive)
            except KeyError:
                a = -1  # (the model check names it)
            clamped = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
            if a >= 0:
                servo = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
                kp, kv = builder.servo_gains(model, a)
                ratio = kv / kp if kp else 0.0
                if clamped and model.actuator_ctrllimited[a]:
                    ctrl = tuple(float(c) for c in model.actuator_ctrlrange[a])
                forced = bool(model.actuator_forcelimited[a] or model.jnt_actfrclimited[jid])
            _LIMITS.clear()
            _LIMITS[key] = DriveLimits(reach, ctrl, ratio, servo, forced)
        return _LIMITS[key]


@dataclass(frozen=True)
class DriveLimits:
    """The drive's joint range as a reach from 0 (inf when unlimited), its servo's control
    range as MuJoCo clamps it ((-inf, inf) when not), kv / kp of the servo (its feed-forward
    control is xi + kv / kp xi'), the servo's name, and whether its force is limited (its
    ``forcerange``, or the joint's ``actuatorfrcrange``)."""

    reach: float
    ctrl: tuple[float, float]
    ratio: float
    servo: str
    force_limited: bool = False


_LIMITS: dict[tuple, DriveLimits] = {}


def invalid_reason(
    source: ModelFile, point: Mapping[str, float], timestep: float, T: float
) -> str | None:
    """Why `point` of the mjcf scenario cannot be simulated (one line), or None.

    ``omega`` and ``amplitude`` finite; ``omega`` nonzero with two steps per period and two
    periods in ``T`` (the drift rate averages over whole periods); ``|amplitude|`` within the
    drive's joint range, and the servo's control, whose peak is
    ``|amplitude| sqrt(1 + (kv omega / kp)^2)``, within its ``ctrlrange`` (beyond either,
    MuJoCo would clip the input silently); and no force limit on the servo or the drive, whose
    clipping no bound before the run can rule out."""
    p = {n: float(point[n]) for n in MJCF_PARAMETERS}
    for name, value in p.items():
        if not math.isfinite(value):
            return f"{name} = {value!r}: every parameter must be finite"
    omega = p["omega"]
    if omega == 0:
        return "omega = 0: no input period (the drift rate averages over periods)"
    if abs(omega) * timestep > math.pi:
        return f"omega = {omega:g}: fewer than two timesteps (h = {timestep:g}) per input period"
    if T < 2 * 2 * math.pi / abs(omega):
        return f"T = {T:g} s is shorter than two input periods at omega = {omega:g} (no drift rate)"
    try:
        limits = source.limits()
    except (OSError, ValueError) as exc:
        return str(exc)
    if abs(p["amplitude"]) > limits.reach:
        return (
            f"amplitude = {p['amplitude']:g} is beyond {source.drive}'s joint range "
            f"+-{limits.reach:g}: the joint limit would clip the input"
        )
    peak = abs(p["amplitude"]) * math.hypot(1.0, limits.ratio * omega)
    lo, hi = limits.ctrl
    if peak > min(-lo, hi):
        return (
            f"amplitude = {p['amplitude']:g} at omega = {omega:g} needs a servo control of "
            f"+-{peak:g}, beyond {limits.servo}'s ctrlrange [{lo:g}, {hi:g}]: MuJoCo would "
            "clamp it"
        )
    if limits.force_limited:  # (the force it needs depends on the run: no bound before it)
        return (
            f"{limits.servo} has a force limit (forcerange, or {source.drive}'s "
            "actuatorfrcrange) that may clip the input without a trace in the row: sweep a "
            "file without it"
        )
    return None


def separation(
    model: mujoco.MjModel,
    fluid: FluidModel,
    pair: tuple[int, int],
    qpos: np.ndarray,
    data: mujoco.MjData | None = None,
) -> np.ndarray:
    """Centre distance of spheres `pair` at each row of `qpos` (MuJoCo's kinematics, on `data`
    if given: its qpos and positions are overwritten)."""
    data = mujoco.MjData(model) if data is None else data
    a, b = (int(fluid.spheres[i].geom) for i in pair)
    d = np.empty(len(qpos))
    for k, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        d[k] = math.dist(data.geom_xpos[a], data.geom_xpos[b])
    return d
