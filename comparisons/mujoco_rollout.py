"""MuJoCo rollouts of the coupled-sphere models (the fluid is the model's engine plugin).

Any mechanism the plugin integrates: spheres on slide, hinge, ball or free joints, in nested
chains, welded to other bodies or fixed to the world, under any integrator the plugin supports
(:func:`hydro_plugin.check` names the integrator otherwise). qpos holds quaternions for ball and
free joints (nq != nv); :meth:`Rollout.joint` and :meth:`Rollout.joint_velocity` slice it per
joint. A bad mechanism is refused before any step with an error that names the body: a tagged
body without a sphere geom (:func:`hydro_plugin.check`), two spheres overlapping at the start
(:func:`hydro_plugin.state.check_separation`, on the state the run starts from).

Commanded internal masses follow an :class:`~comparisons.inputs.Input` through their position
servo (with velocity feed-forward, :func:`mjcf.builder.servo_ctrl`). The servo target is set by a
MuJoCo control callback from the time MuJoCo is evaluating, so every RK4 stage sees the command at
its own time (a control held over the step would make the command only first-order accurate).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field

import mujoco
import numpy as np

import hydro_plugin
from comparisons.inputs import Input
from hydro_plugin.declaration import FluidModel
from hydro_plugin.state import (
    check_separation,
    linear_momentum,
    set_zero_sphere_momenta,
    sphere_centres,
    total_energy,
)
from mjcf.builder import servo_ctrl, servo_gains

#: qpos and qvel widths per joint type (free: position + quaternion; ball: quaternion).
_WIDTHS = {
    int(mujoco.mjtJoint.mjJNT_FREE): (7, 6),
    int(mujoco.mjtJoint.mjJNT_BALL): (4, 3),
    int(mujoco.mjtJoint.mjJNT_SLIDE): (1, 1),
    int(mujoco.mjtJoint.mjJNT_HINGE): (1, 1),
}
_SCALAR = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))


@dataclass
class Rollout:
    """Samples of a MuJoCo run. Sphere centres are in world coordinates (n, nspheres, 3).

    ``qpos`` (n, nq) and ``qvel`` (n, nv) are MuJoCo's (quaternions for ball and free joints);
    ``joint_slices`` holds, per joint in ``joint_names``, its (qposadr, nqpos, dofadr, ndof).
    """

    t: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    centres: np.ndarray
    ctrl_target: np.ndarray  # commanded xi at each sample, (n, ncommanded)
    joint_names: tuple[str, ...]
    commanded: tuple[str, ...]
    contact_time: float | None = None
    energy: np.ndarray | None = None
    momentum: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    joint_slices: tuple[tuple[int, int, int, int], ...] = ()

    def _slice(self, name: str) -> tuple[int, int, int, int]:
        if name not in self.joint_names:
            raise KeyError(f"no joint '{name}'; joints are {self.joint_names}")
        k = self.joint_names.index(name)
        return self.joint_slices[k] if self.joint_slices else (k, 1, k, 1)

    def joint(self, name: str) -> np.ndarray:
        """qpos samples of joint `name`: (n,) for a slide or hinge, (n, 4) for a ball joint's
        quaternion, (n, 7) for a free joint's position and quaternion."""
        adr, width, _, _ = self._slice(name)
        return self.qpos[:, adr] if width == 1 else self.qpos[:, adr : adr + width]

    def joint_velocity(self, name: str) -> np.ndarray:
        """qvel samples of joint `name`: (n,), or (n, 3) angular velocity for a ball joint,
        (n, 6) linear (world frame) then angular (body frame) velocity for a free joint."""
        _, _, adr, width = self._slice(name)
        return self.qvel[:, adr] if width == 1 else self.qvel[:, adr : adr + width]

    @property
    def separation(self) -> np.ndarray:
        """Distance between the centres of the first two spheres."""
        return np.linalg.norm(self.centres[:, 1] - self.centres[:, 0], axis=1)


def servo_for_joint(model: mujoco.MjModel, joint: str) -> int:
    """Id of the actuator driving joint `joint` (raises KeyError naming the joint)."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid < 0:
        raise KeyError(f"model has no joint '{joint}'")
    for a in range(model.nu):
        if (
            model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_trnid[a, 0] == jid
        ):
            return a
    raise KeyError(f"joint '{joint}' has no servo: it is not a commanded internal mass")


def _joints(model: mujoco.MjModel) -> tuple[tuple[str, ...], tuple[tuple[int, int, int, int], ...]]:
    """Every joint's name (``#j`` when unnamed) and its (qposadr, nqpos, dofadr, ndof)."""
    names, slices = [], []
    for j in range(model.njnt):
        nq, nv = _WIDTHS[int(model.jnt_type[j])]
        names.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}")
        slices.append((int(model.jnt_qposadr[j]), nq, int(model.jnt_dofadr[j]), nv))
    return tuple(names), tuple(slices)


def _scalar_joint(model: mujoco.MjModel, joint: str, role: str) -> tuple[int, int]:
    """(qposadr, dofadr) of the slide or hinge joint `joint` (raises naming it otherwise;
    `role` says why it must be one)."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid < 0:
        raise KeyError(f"model has no joint '{joint}'")
    if int(model.jnt_type[jid]) not in _SCALAR:
        kind = mujoco.mjtJoint(int(model.jnt_type[jid])).name.removeprefix("mjJNT_").lower()
        raise ValueError(f"joint '{joint}' is a {kind} joint; {role} must be a slide or hinge")
    return int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])


def initial_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    inputs: Mapping[str, Input],
    t0: float = 0.0,
    fluid: FluidModel | None = None,
    displaced: Mapping[str, float] | None = None,
) -> None:
    """Set the scenario initial state in `data` (the convention used everywhere).

    Spheres at the model's initial positions (qpos0); commanded masses at their input's value at
    t0, moving with the input's rate; compliant masses at rest at 0 (or at the position given in
    `displaced`, by joint name); the velocities of the dofs that move sphere centres such that
    the generalized momentum dL/dq' along each is zero
    (:func:`hydro_plugin.state.set_zero_sphere_momenta`, any joint type). Commanded and
    displaced joints are slides or hinges (one coordinate each). Raises DeclarationError naming
    the spheres if two of them overlap.
    """
    fluid = fluid or hydro_plugin.read_fluid_model(model)
    mujoco.mj_resetData(model, data)
    data.time = t0
    for joint, position in (displaced or {}).items():
        if joint in inputs:
            raise ValueError(f"joint '{joint}' is commanded; its position comes from its input")
        data.qpos[_scalar_joint(model, joint, "a displaced joint")[0]] = position
    for joint, inp in inputs.items():
        servo_for_joint(model, joint)
        adr, dof = _scalar_joint(model, joint, "a commanded joint")
        data.qpos[adr] = inp.value(t0)
        data.qvel[dof] = inp.rate(t0)
    set_zero_sphere_momenta(model, data, fluid)


def rollout(
    model: mujoco.MjModel,
    inputs: Mapping[str, Input],
    t_end: float,
    *,
    sample_every: int = 1,
    stop_at_contact: bool = True,
    record_invariants: bool = False,
    data: mujoco.MjData | None = None,
    progress: Callable[[float], None] | None = None,
) -> Rollout:
    """Run `model` with the fluid plugin from the scenario initial state to `t_end`.

    `inputs` maps commanded joint names ('xi1', 'eta1', ...) to their inputs. Samples are taken
    every `sample_every` steps (and at the start). With `stop_at_contact`, the run ends at the
    first step where two spheres touch (centre distance <= R_i + R_j). `record_invariants` adds
    total energy and linear momentum at each sample. `progress` is called with the fraction done.
    `data`: start from its state instead of the scenario initial state (any joint velocities).
    Any joint type and any integrator the plugin supports. Raises DeclarationError naming the
    body for a bad mechanism (a tagged body without a sphere geom, spheres overlapping at the
    start), and RuntimeError if MuJoCo reports a warning or the state becomes non-finite.
    """
    if not t_end > 0:
        raise ValueError(f"t_end must be positive, got {t_end!r}")
    fluid = hydro_plugin.check(model)
    with _commanding(model, inputs):
        if data is None:
            data = mujoco.MjData(model)
            initial_state(model, data, inputs, fluid=fluid)
        mujoco.mj_kinematics(model, data)  # the start state's spheres, before the plugin runs
        check_separation(fluid, sphere_centres(fluid, data))
        mujoco.mj_forward(model, data)
        h = model.opt.timestep
        nsteps = int(round((t_end - data.time) / h))
        nsamples = nsteps // sample_every + 1
        names, slices = _joints(model)
        out = {
            "t": np.empty(nsamples),
            "qpos": np.empty((nsamples, model.nq)),
            "qvel": np.empty((nsamples, model.nv)),
            "centres": np.empty((nsamples, len(fluid.spheres), 3)),
            "target": np.empty((nsamples, len(inputs))),
        }
        energy = np.empty(nsamples) if record_invariants else None
        momentum = np.empty((nsamples, 3)) if record_invariants else None
        contact_radius = [(i, j, fluid.spheres[i].R + fluid.spheres[j].R) for i, j in fluid.pairs]
        contact_time = None
        k = 0
        for step in range(nsteps + 1):
            # after mj_step, xpos still holds the kinematics of the step's start: bring it to
            # the current qpos before reading sphere centres (the dynamics are not affected)
            mujoco.mj_kinematics(model, data)
            centres = sphere_centres(fluid, data)
            if step % sample_every == 0:
                out["t"][k] = data.time
                out["qpos"][k] = data.qpos
                out["qvel"][k] = data.qvel
                out["centres"][k] = centres
                out["target"][k] = [inp.value(data.time) for inp in inputs.values()]
                if record_invariants:
                    energy[k] = total_energy(model, data, fluid)
                    momentum[k] = linear_momentum(model, data, fluid)
                k += 1
            if step == nsteps:
                break
            if stop_at_contact:
                c = centres.tolist()
                if any(math.dist(c[i], c[j]) <= r for i, j, r in contact_radius):
                    contact_time = float(data.time)
                    break
            mujoco.mj_step(model, data)
            if data.warning.number.any():
                _check_warnings(model, data)
            if progress is not None and step % 1000 == 0:
                progress(step / nsteps)
        if progress is not None:
            progress(1.0)
    return Rollout(
        t=out["t"][:k],
        qpos=out["qpos"][:k],
        qvel=out["qvel"][:k],
        centres=out["centres"][:k],
        ctrl_target=out["target"][:k],
        joint_names=names,
        commanded=tuple(inputs),
        contact_time=contact_time,
        energy=None if energy is None else energy[:k],
        momentum=None if momentum is None else momentum[:k],
        joint_slices=slices,
    )


@contextmanager
def _commanding(model: mujoco.MjModel, inputs: Mapping[str, Input]) -> Iterator[None]:
    """Drive the servos of `model` from `inputs` at MuJoCo's current time while inside."""
    servos = [(servo_for_joint(model, j), inp) for j, inp in inputs.items()]
    servos = [(a, inp, servo_gains(model, a)) for a, inp in servos]  # (read once: 2 us a call)
    address = model._address
    previous = mujoco.get_mjcb_control()

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if m._address == address:
            t = d.time
            for actuator, inp, gains in servos:
                d.ctrl[actuator] = servo_ctrl(m, actuator, inp.value(t), inp.rate(t), gains)
        elif previous is not None:
            previous(m, d)

    mujoco.set_mjcb_control(control)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(previous)


def _check_warnings(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Raise RuntimeError naming the first warning MuJoCo counted in `data`, if any."""
    for name, w in mujoco.mjtWarning.__members__.items():
        if name != "mjNWARNING" and data.warning[int(w)].number > 0:
            raise RuntimeError(
                f"MuJoCo warning {name} at t = {data.time:.6g} "
                f"(info {data.warning[int(w)].lastinfo})"
            )


__all__ = ["Rollout", "initial_state", "rollout", "servo_for_joint"]
