"""dm_control plumbing shared by the coupled-sphere tasks: Physics, task base class, environment.

The fluid is part of the model (the engine plugin declared in its MJCF), so a plain
``dm_control.mujoco.Physics.from_xml_path`` already simulates it. :class:`HydroPhysics` adds the
fluid's bookkeeping (sphere centres, contact) and the stepping below.

Stepping
--------
dm_control's default ``legacy_step=True`` finishes a step with ``mj_step2`` and runs ``mj_step1``
on the new state: the passive stage, where the fluid's exact coupled solve runs, comes before the
agent's next action is written to ``ctrl``. The plugin notices that the controls changed and
redoes that step (:mod:`hydro_plugin.engine.compute`), so legacy stepping is exact, at the cost
of one extra step per control step. :func:`make_environment` therefore builds environments with
``legacy_step=False``: every physics step is a plain ``mj_step`` after the action is set, so an
environment rollout is bit-for-bit the MuJoCo rollout ``ctrl = action; mj_step x n_sub_steps``
(tests/test_envs.py checks it). After the ``n_sub_steps`` steps the position stage is refreshed
(``mj_kinematics``, ``mj_comPos``, ``mj_camlight``: pure functions of ``qpos``) so that the
observations and ``physics.render`` belong to the returned state.

Without the fluid
-----------------
:func:`without_fluid` recompiles an environment's model with the fluid removed
(:func:`mjcf.fluid.remove_fluid`: the same mechanism in vacuum, masses and ballast kept) and keeps
its task, control step and time limit: the baseline against which the fluid's cost in an
environment is measured (``scripts/bench_envs.py``). The sphere bookkeeping (centres, contact,
observations) keeps the fluid's declaration.
"""

from __future__ import annotations

import collections
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

import hydro_plugin
from hydro_plugin.declaration import FluidModel
from hydro_plugin.state import set_zero_sphere_momenta, sphere_centres
from mjcf import builder, fluid, upgrade

#: Default control step (s): 20 physics steps at the shipped timestep 5e-4.
DEFAULT_CONTROL_TIMESTEP = 0.01
#: Default episode length (s).
DEFAULT_TIME_LIMIT = 60.0


class HydroPhysics(dm_mujoco.Physics):
    """A dm_control Physics of a model with the fluid, and the fluid's bookkeeping.

    Create it with :meth:`from_xml_path`, :meth:`from_xml_string` or :meth:`from_config`.
    """

    _fluid: FluidModel | None = None
    #: The MJCF text and folder the model was compiled from (what :func:`without_fluid`
    #: recompiles); None for :meth:`from_model`.
    _source: tuple[str, str | None] | None = None
    #: The fluid declaration kept by a physics whose fluid was removed (:func:`without_fluid`).
    _vacuum: FluidModel | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_xml_path(cls, file_path: str | Path) -> HydroPhysics:
        # compiled with mujoco directly, then wrapped: dm_control's own MjModel.from_xml_* keeps
        # the last parsed model in a module global
        physics = cls.from_model(dm_mujoco.wrapper.MjModel(hydro_plugin.load_model(file_path)))
        physics._source = (Path(file_path).read_text(), str(Path(file_path).resolve().parent))
        return physics

    @classmethod
    def from_xml_string(cls, xml_string: str, assets: dict | None = None) -> HydroPhysics:
        model = mujoco.MjModel.from_xml_string(xml_string, assets or {})
        physics = cls.from_model(dm_mujoco.wrapper.MjModel(model))
        physics._source = (xml_string, None) if not assets else None
        return physics

    @classmethod
    def from_model(cls, model) -> HydroPhysics:
        """Physics of a ``dm_control.mujoco.wrapper.MjModel``."""
        return cls(dm_mujoco.wrapper.MjData(model))

    @classmethod
    def from_config(cls, config: builder.SystemConfig) -> HydroPhysics:
        """Physics of a :class:`mjcf.builder.SystemConfig` (through its full-precision MJCF)."""
        return cls.from_xml_string(builder.to_xml(config))

    def _reload_from_data(self, data) -> None:
        super()._reload_from_data(data)
        self._fluid = self._vacuum or hydro_plugin.check(self.model.ptr)

    # ------------------------------------------------------------------ stepping
    def step(self, nstep: int = 1) -> None:
        """Advance `nstep` steps; without legacy stepping, full ``mj_step`` s with the current
        ctrl, then a refresh of the positions."""
        if self.legacy_step:
            super().step(nstep)
            return
        m, d = self.model.ptr, self.data.ptr
        with self.check_invalid_state():
            mujoco.mj_step(m, d, nstep)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_camlight(m, d)

    # ------------------------------------------------------------------ accessors
    @property
    def fluid(self) -> FluidModel:
        """The model's fluid declaration (rho, variant, spheres)."""
        return self._fluid

    def sphere_centres(self) -> np.ndarray:
        """World positions of the sphere centres, shape (n, 3)."""
        return np.array(sphere_centres(self.fluid, self.data.ptr))

    def separation(self) -> float:
        """Distance between the centres of sphere 1 and sphere 2."""
        c = self.sphere_centres()
        return float(np.linalg.norm(c[1] - c[0]))

    def radii(self) -> np.ndarray:
        """The fluid spheres' radii as the model has them now (``geom_size``: an edit between
        episodes, as domain randomization makes, is followed, as the plugin follows it)."""
        return np.array([self.model.geom_size[s.geom, 0] for s in self.fluid.spheres])

    def contact_distance(self) -> float:
        """R1 + R2: the centre distance at which spheres 1 and 2 touch."""
        R = self.radii()
        return float(R[0] + R[1])

    def in_contact(self) -> bool:
        """Whether any two fluid spheres touch (centre distance <= R_i + R_j)."""
        R = self.radii()
        c = self.sphere_centres()
        return any(np.linalg.norm(c[j] - c[i]) <= R[i] + R[j] for i, j in self.fluid.pairs)

    def sphere_joints(self) -> np.ndarray:
        """Ids of the joints that move a fluid sphere (x1, y1, x2, ...), in model order."""
        return np.flatnonzero(np.isin(self.model.jnt_bodyid, self.fluid.bodies))

    def mass_joints(self) -> np.ndarray:
        """Ids of the internal-mass joints (xi1, xi2 or eta*), in model order."""
        return np.setdiff1d(np.arange(self.model.njnt), self.sphere_joints())

    def joint_names(self, joints: np.ndarray) -> list[str]:
        return [self.model.id2name(int(j), "joint") for j in joints]

    def actuated_joints(self) -> np.ndarray:
        """Joint driven by each actuator (the commanded masses), in actuator order."""
        return np.array(self.model.actuator_trnid[:, 0], dtype=int)


class HydroEnvironment(control.Environment):
    """``control.Environment`` whose ``close()`` frees the physics."""

    def close(self) -> None:
        physics = self._physics
        if getattr(physics, "_data", None) is not None:
            physics.free()


def make_environment(
    physics: HydroPhysics,
    task: control.Task,
    time_limit: float = DEFAULT_TIME_LIMIT,
    environment_kwargs: dict | None = None,
) -> HydroEnvironment:
    """The environment of `task` on `physics`, with ``legacy_step=False`` unless asked for.

    `environment_kwargs` go to ``control.Environment`` (``n_sub_steps`` or ``control_timestep``,
    ``time_limit``, ``flat_observation``); without either step argument the control step is
    :data:`DEFAULT_CONTROL_TIMESTEP` (an integer multiple of the physics timestep, else dm_control
    raises).
    """
    kwargs = dict(environment_kwargs or {})
    kwargs.setdefault("legacy_step", False)
    kwargs.setdefault("time_limit", time_limit)
    if "n_sub_steps" not in kwargs and "control_timestep" not in kwargs:
        kwargs["control_timestep"] = DEFAULT_CONTROL_TIMESTEP
    return HydroEnvironment(physics, task, **kwargs)


def without_fluid(env: HydroEnvironment) -> HydroEnvironment:
    """`env` (in place, returned) with its model recompiled without the fluid
    (:func:`mjcf.fluid.remove_fluid`), its task, control step and time limit unchanged.

    For measuring what the fluid costs (``scripts/bench_envs.py``); the sphere bookkeeping keeps
    the fluid's declaration. Raises ValueError for a physics not built from MJCF
    (:meth:`HydroPhysics.from_xml_path`, :meth:`~HydroPhysics.from_xml_string`, the tasks' own).
    """
    physics = env.physics
    if physics._source is None:
        raise ValueError("without_fluid needs a physics built from MJCF (from_xml_path/_string)")
    text, folder = physics._source
    if upgrade.is_legacy(text):
        text = upgrade.upgrade_xml(text)
    spec = mujoco.MjSpec.from_string(text)
    if folder is not None:
        spec.modelfiledir = folder
    model = fluid.remove_fluid(spec).compile()
    physics._vacuum = physics.fluid
    physics._reload_from_model(dm_mujoco.wrapper.MjModel(model))
    return env


class SphereTask(base.Task):
    """Common part of the coupled-sphere tasks.

    Actions: one servo target per commanded internal mass (actuator order, e.g. ``servo_xi1``,
    ``servo_xi2``), the commanded position of the mass relative to its sphere centre. The spec is
    bounded by the joint range (``jnt_range``, +-1.7 for R = 2); actions outside it are clipped
    to it, non-finite ones or ones of the wrong shape raise ValueError. No velocity feed-forward is
    applied: the servo (critically damped, natural frequency ``servo_omega``, 500 rad/s unless a
    model keyword sets it, the same at every ``timestep``) then lags a moving target by about
    ``2/omega`` = 4 ms (``mjcf.builder.servo_ctrl`` gives the feed-forward control if a scripted
    controller wants it). The action is held over the control step.

    Initial state (the project's convention, ``comparisons.mujoco_rollout.initial_state``): spheres
    at the model's positions, each coordinate displaced by ``uniform(-noise, noise)`` drawn from
    the task's random state (``noise=0`` gives the model's positions exactly); every internal mass
    at 0 and at rest; sphere velocities such that each sphere's generalized momentum is zero
    (:func:`hydro_plugin.state.set_zero_sphere_momenta`; zero here, as the masses are at rest).

    Common observations (float64 arrays): ``sphere_positions`` (qpos of the sphere joints, model
    order: x1, [y1,] x2, [y2]), ``sphere_velocities`` (their qvel), ``separation`` (1,) centre
    distance, ``mass_positions`` / ``mass_velocities`` (qpos / qvel of every internal-mass joint,
    commanded and compliant, model order: xi1, xi2).

    Termination: when two spheres touch (centre distance <= R1 + R2) the episode ends with
    discount 0 (the fluid model is a far-field series, and in contact MuJoCo's constraint response
    ignores the fluid's configuration-dependent inertia); otherwise at the time limit with
    discount 1.
    """

    def __init__(self, random=None, noise: float = 0.1) -> None:
        super().__init__(random=random)
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be a finite number >= 0, got {noise!r}")
        self._noise = float(noise)
        #: Sphere centres (n, 2) of the current episode before the noise was added.
        self.start_positions: np.ndarray | None = None

    # ------------------------------------------------------------------ actions
    def action_spec(self, physics: HydroPhysics) -> specs.BoundedArray:
        joints = physics.actuated_joints()
        lo, hi = physics.model.jnt_range[joints].T
        names = [physics.model.id2name(a, "actuator") for a in range(physics.model.nu)]
        return specs.BoundedArray(
            shape=(physics.model.nu,),
            dtype=np.float64,
            minimum=np.array(lo, dtype=np.float64),
            maximum=np.array(hi, dtype=np.float64),
            name="\t".join(names),
        )

    def before_step(self, action, physics: HydroPhysics) -> None:
        spec = self.action_spec(physics)
        physics.set_control(np.clip(checked_action(action, spec), spec.minimum, spec.maximum))

    # ------------------------------------------------------------------ episodes
    def initial_positions(self, physics: HydroPhysics) -> np.ndarray:
        """Sphere centres (n, 2) before noise: the model's (override to move them)."""
        return physics.sphere_centres()[:, :2].copy()

    def initialize_episode(self, physics: HydroPhysics) -> None:
        m, d = physics.model.ptr, physics.data.ptr
        mujoco.mj_resetData(m, d)
        mujoco.mj_kinematics(m, d)
        positions = self.initial_positions(physics)
        self.start_positions = positions.copy()
        if self._noise > 0:
            positions = positions + self.random.uniform(-self._noise, self._noise, positions.shape)
        for i, body in enumerate(physics.fluid.bodies):
            for j in np.flatnonzero(m.jnt_bodyid == body):
                axis = np.flatnonzero(m.jnt_axis[j])[0]
                d.qpos[m.jnt_qposadr[j]] = positions[i, axis]
        d.qpos[m.jnt_qposadr[physics.mass_joints()]] = 0.0
        d.qvel[:] = 0.0
        set_zero_sphere_momenta(m, d, physics.fluid)
        super().initialize_episode(physics)

    # ------------------------------------------------------------------ observations
    def get_observation(self, physics: HydroPhysics) -> collections.OrderedDict:
        m, d = physics.model.ptr, physics.data.ptr
        spheres, masses = physics.sphere_joints(), physics.mass_joints()
        obs = collections.OrderedDict()
        obs["sphere_positions"] = np.array(d.qpos[m.jnt_qposadr[spheres]])
        obs["sphere_velocities"] = np.array(d.qvel[m.jnt_dofadr[spheres]])
        obs["separation"] = np.array([physics.separation()])
        obs["mass_positions"] = np.array(d.qpos[m.jnt_qposadr[masses]])
        obs["mass_velocities"] = np.array(d.qvel[m.jnt_dofadr[masses]])
        return obs

    def get_termination(self, physics: HydroPhysics) -> float | None:
        return 0.0 if physics.in_contact() else None


def checked_action(action, spec) -> np.ndarray:
    """`action` (or its continuous_actions) as a float array of `spec`'s shape; ValueError naming
    the actuators for a wrong shape or a non-finite entry."""
    action = getattr(action, "continuous_actions", action)
    try:
        values = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action must be an array of {spec.shape[0]} floats: {exc}") from exc
    if values.shape != spec.shape:
        raise ValueError(
            f"action must have shape {spec.shape} (targets for {spec.name.split()}), "
            f"got shape {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError(f"action must be finite, got {values.tolist()}")
    return values
