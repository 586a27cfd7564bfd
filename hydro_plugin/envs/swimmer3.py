"""The three-sphere swimmer task (issue 10, item 9): swim along +x by stroking two joints.

The model is :mod:`mjcf.swimmer3` (three spheres R = 1 on the x axis, rho = 1, shell masses 1,
no external force): the middle sphere slides freely on ``x``, the stroke joints ``d12`` and
``d23`` (the centre distances of the neighbours to it) are driven by position servos of
physical gains (omega = 100 rad/s, critically damped; :data:`mjcf.swimmer3.SERVO_OMEGA` says
why). With no external force the total linear
momentum stays zero, so the swimmer moves only through the geometric phase of its stroke: a
reciprocal stroke (one joint at a time, or both in phase) gets nowhere, a loop in (d12, d23)
advances it by the loop's zero-impulse integral (about 0.029 per cycle for d12 = 3 + 0.5 cos t,
d23 = 3 + 0.5 sin t; comparisons/scenarios/swimmer.py).

With no model keyword the shipped ``mjcf/swimmer3.xml`` is loaded; keywords of
:func:`mjcf.swimmer3.build_spec` (``rho``, ``R``, ``shell``, ``omega``, ``damping_ratio``,
``timestep``, ``integrator``, ``variant``) build that variant instead.
"""

from __future__ import annotations

import collections
import math

import mujoco
import numpy as np
from dm_control.suite import base as suite_base
from dm_env import specs

from hydro_plugin.envs import base
from mjcf import swimmer3

DOMAIN = "swimmer3"
#: The stroke joints, in actuator order.
STROKE_JOINTS = ("d12", "d23")
#: Scripted baseline: the stroke d12 = 3 + A cos t, d23 = 3 + A sin t (rad/s, amplitude).
STROKE_FREQUENCY = 1.0
STROKE_AMPLITUDE = 0.5


def centre_x(physics: base.HydroPhysics) -> float:
    """x of the swimmer's centre, the mean of the three sphere centres."""
    return float(physics.sphere_centres()[:, 0].mean())


def scripted_stroke(t: float, reverse: bool = False) -> np.ndarray:
    """Action of the scripted baseline at time `t`: the stroke (d12 - 3, d23 - 3) =
    A (cos w t, sin w t), d23 lagging d12 by a quarter period; `reverse` runs the loop the other
    way round, A (sin w t, cos w t) (d12 lagging): the mirror image x -> -x of the forward
    stroke, which swaps d12 and d23, so it swims the same distance the other way."""
    c, s = math.cos(STROKE_FREQUENCY * t), math.sin(STROKE_FREQUENCY * t)
    return STROKE_AMPLITUDE * (np.array([s, c]) if reverse else np.array([c, s]))


class Swim(suite_base.Task):
    """Swim along +x.

    Action: (2,) servo targets of the stroke joints (d12, d23) measured from the rest distance
    3, in [-0.8, 0.8] (the safe range [2.2, 3.8] of the centre distances: the spheres, of
    R = 1, touch at 2); actions outside are clipped, non-finite ones or ones of the wrong shape
    raise ValueError. The action is held over the control step (no feed-forward); the zero
    action holds the rest stroke. Observations (float64): ``stroke`` (2,) = (d12, d23),
    ``stroke_rates`` (2,), ``centre_velocity`` (1,) = x' + (d23' - d12')/3, the velocity of the
    mean of the three sphere centres. Reward: that centre's velocity along +x averaged over the
    control step, (c(t + dt) - c(t)) / dt, so that the rewards times dt sum to the distance
    travelled. Initial state: every sphere at rest, d12 and d23 at 3 + uniform(-noise, noise)
    (noise 0 by default); the total momentum is then zero and stays so. Termination: contact
    (any centre distance <= 2) with discount 0, which the safe range prevents; else the time
    limit (60 s).
    """

    def __init__(self, random=None, noise: float = 0.0) -> None:
        super().__init__(random=random)
        if not (np.isfinite(noise) and 0 <= noise <= 0.8):
            raise ValueError(f"noise must be a finite number in [0, 0.8], got {noise!r}")
        self._noise = float(noise)
        self._previous: tuple[float, float] | None = None  # (time, centre x) at the step start

    # ------------------------------------------------------------------ actions
    def action_spec(self, physics: base.HydroPhysics) -> specs.BoundedArray:
        lo, hi = swimmer3.SAFE_RANGE
        rest = swimmer3.REST_DISTANCE
        return specs.BoundedArray(
            shape=(2,),
            dtype=np.float64,
            minimum=np.full(2, lo - rest),
            maximum=np.full(2, hi - rest),
            name="\t".join(f"servo_{joint}" for joint in STROKE_JOINTS),
        )

    def before_step(self, action, physics: base.HydroPhysics) -> None:
        spec = self.action_spec(physics)
        values = base.checked_action(action, spec)
        targets = swimmer3.REST_DISTANCE + np.clip(values, spec.minimum, spec.maximum)
        for joint, target in zip(STROKE_JOINTS, targets, strict=True):
            physics.data.ctrl[physics.model.name2id(f"servo_{joint}", "actuator")] = target
        self._previous = (float(physics.data.time), centre_x(physics))

    # ------------------------------------------------------------------ episodes
    def initialize_episode(self, physics: base.HydroPhysics) -> None:
        m, d = physics.model.ptr, physics.data.ptr
        mujoco.mj_resetData(m, d)
        for joint in STROKE_JOINTS:
            offset = self.random.uniform(-self._noise, self._noise) if self._noise > 0 else 0.0
            d.qpos[m.joint(joint).qposadr[0]] = swimmer3.REST_DISTANCE + offset
            d.ctrl[m.actuator(f"servo_{joint}").id] = swimmer3.REST_DISTANCE
        d.qvel[:] = 0.0  # at rest: zero momentum
        mujoco.mj_kinematics(m, d)
        self._previous = None
        super().initialize_episode(physics)

    # ------------------------------------------------------------------ observations
    def get_observation(self, physics: base.HydroPhysics) -> collections.OrderedDict:
        m, d = physics.model.ptr, physics.data.ptr
        q = np.array([d.qpos[m.joint(j).qposadr[0]] for j in STROKE_JOINTS])
        v = np.array([d.qvel[m.joint(j).dofadr[0]] for j in STROKE_JOINTS])
        x_dot = d.qvel[m.joint("x").dofadr[0]]
        obs = collections.OrderedDict()
        obs["stroke"] = q
        obs["stroke_rates"] = v
        obs["centre_velocity"] = np.array([x_dot + (v[1] - v[0]) / 3.0])
        return obs

    def get_reward(self, physics: base.HydroPhysics) -> float:
        if self._previous is None:
            return 0.0
        t0, c0 = self._previous
        dt = float(physics.data.time) - t0
        return (centre_x(physics) - c0) / dt if dt > 0 else 0.0

    def get_termination(self, physics: base.HydroPhysics) -> float | None:
        return 0.0 if physics.in_contact() else None


def swim(
    time_limit: float = base.DEFAULT_TIME_LIMIT,
    environment_kwargs: dict | None = None,
    **kwargs: object,
) -> base.HydroEnvironment:
    """``swimmer3-swim``: swim along +x (see :class:`Swim`).

    Task keywords: ``noise`` (0), ``random``; any other keyword is a model parameter of
    :func:`mjcf.swimmer3.build_spec`, but for ``distance`` and ``R``: the task's actions, reset
    and contact test are made for the rest distance 3 of unit spheres. The control step is
    0.01 s (20 physics steps of 5e-4 s).
    """
    fixed = sorted(set(kwargs) & {"distance", "R"})
    if fixed:
        raise ValueError(
            f"swimmer3-swim: {', '.join(fixed)} cannot be set: the task's actions, reset and "
            f"contact test are made for unit spheres at rest distance {swimmer3.REST_DISTANCE:g} "
            f"(build the model with mjcf.swimmer3 and a task of your own for others)"
        )
    task_kwargs = {k: v for k, v in kwargs.items() if k in ("noise", "random")}
    model_kwargs = {k: v for k, v in kwargs.items() if k not in task_kwargs}
    if model_kwargs:
        physics = base.HydroPhysics.from_xml_string(swimmer3.to_xml(**model_kwargs))
    else:
        physics = base.HydroPhysics.from_xml_path(swimmer3.path())
    return base.make_environment(physics, Swim(**task_kwargs), time_limit, environment_kwargs)


#: Task name (without the domain) -> constructor.
TASKS = {"swim": swim}
