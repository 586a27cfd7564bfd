"""Line-of-centres tasks: two spheres on the x axis (the paper's Sec. II).

``attract`` and ``repel`` use the ``line`` model (both internal masses xi1, xi2 commanded);
``hold`` uses ``line_compliant`` (xi1 commanded, xi2 on a spring of stiffness k). With no model
keyword the shipped MJCF (``mjcf.path("line")`` / ``mjcf.path("line_compliant")``) is loaded;
any keyword of :func:`mjcf.builder.line` / :func:`mjcf.builder.line_compliant` (``rho``, ``R``,
``m``, ``mu``, ``k``, ``damping``, ``x0``, ``timestep``, ``integrator``, ``variant``,
``servo_omega``) builds that variant instead.

Common to all three (see :class:`hydro_plugin.envs.base.SphereTask`): the episode starts from the
project's initial-state convention with each sphere displaced by ``uniform(-noise, noise)``
(``initial_separation`` first moves the spheres symmetrically about their midpoint to that
separation); the control step is ``n_sub_steps`` physics steps (default 20 x 5e-4 s = 0.01 s);
the time limit is 60 s; touching spheres end the episode with discount 0.
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.utils import rewards

import mjcf
from hydro_plugin.envs import base
from mjcf import builder

DOMAIN = "line"
_DEFAULT_NOISE = 0.1


def _physics(model_name: str, model_kwargs: dict) -> base.HydroPhysics:
    if not model_kwargs:
        return base.HydroPhysics.from_xml_path(mjcf.path(model_name))
    config = builder.PAPER_MODELS[model_name](**model_kwargs)
    return base.HydroPhysics.from_config(config)


class _LineTask(base.SphereTask):
    def __init__(self, random=None, noise=_DEFAULT_NOISE, initial_separation=None) -> None:
        super().__init__(random=random, noise=noise)
        if initial_separation is not None and not (
            np.isfinite(initial_separation) and initial_separation > 0
        ):
            raise ValueError(f"initial_separation must be positive, got {initial_separation!r}")
        self._initial_separation = initial_separation

    def initial_positions(self, physics: base.HydroPhysics) -> np.ndarray:
        positions = super().initial_positions(physics)
        if self._initial_separation is not None:
            if not self._initial_separation > physics.contact_distance():
                raise ValueError(
                    f"initial_separation {self._initial_separation:g} makes the spheres touch "
                    f"(R1 + R2 = {physics.contact_distance():g})"
                )
            middle = positions[:, 0].mean()
            positions[0, 0] = middle - 0.5 * self._initial_separation
            positions[1, 0] = middle + 0.5 * self._initial_separation
        return positions


#: The smallest distance from the start separation to the target (the reward's margin).
MIN_MARGIN = 0.1


class Separation(_LineTask):
    """Drive the separation to a target: ``mode="attract"`` closes it, ``"repel"`` opens it.

    Observations: ``sphere_positions`` (2,) = (x1, x2), ``sphere_velocities`` (2,),
    ``separation`` (1,) = x2 - x1, ``mass_positions`` (2,) = (xi1, xi2), ``mass_velocities`` (2,).
    Action: (2,) servo targets for (xi1, xi2) in [-1.7, 1.7] (the joint range, R = 2).
    Reward in [0, 1]: ``tolerance(d, bounds, margin, sigmoid="gaussian", value_at_margin=0.1)``
    with bounds ``(0, target)`` for attract and ``(target, inf)`` for repel, and margin
    ``|d_model - target|`` (3 for the defaults: reward 0.1 at the start, 1 from the target on).
    Termination: contact (d <= R1 + R2 = 4) ends the episode with discount 0, so an attracting
    agent must stop short of collision; reaching the target does not end it (the agent keeps
    earning 1 while it stays there). Time limit 60 s.
    """

    def __init__(
        self,
        mode: str,
        target: float,
        random=None,
        noise: float = _DEFAULT_NOISE,
        initial_separation: float | None = None,
    ) -> None:
        if mode not in ("attract", "repel"):
            raise ValueError(f"mode must be 'attract' or 'repel', got {mode!r}")
        if not (np.isfinite(target) and target > 0):
            raise ValueError(f"target must be a positive separation, got {target!r}")
        super().__init__(random=random, noise=noise, initial_separation=initial_separation)
        self.mode = mode
        self.target = float(target)
        self._margin: float | None = None

    def initialize_episode(self, physics: base.HydroPhysics) -> None:
        if self.mode == "attract" and not self.target > physics.contact_distance():
            raise ValueError(
                f"attract target {self.target:g} is at or inside contact "
                f"(R1 + R2 = {physics.contact_distance():g})"
            )
        super().initialize_episode(physics)
        start = self.start_positions
        margin = abs(float(np.linalg.norm(start[1] - start[0])) - self.target)
        if not margin >= MIN_MARGIN:
            raise ValueError(
                f"{self.mode}: the start separation is within {MIN_MARGIN:g} of the target "
                f"{self.target:g}, so the reward's margin (their distance) would make it a step; "
                f"start farther from the target"
            )
        self._margin = margin

    def get_reward(self, physics: base.HydroPhysics) -> float:
        bounds = (0.0, self.target) if self.mode == "attract" else (self.target, np.inf)
        margin = self._margin if self._margin is not None else 3.0
        return float(
            rewards.tolerance(
                physics.separation(), bounds=bounds, margin=margin, value_at_margin=0.1
            )
        )


class Hold(_LineTask):
    """Hold the separation at a target with the single commanded mass xi1 (xi2 on its spring).

    Observations: ``sphere_positions`` (2,) = (x1, x2), ``sphere_velocities`` (2,),
    ``separation`` (1,), ``separation_error`` (1,) = separation - target, ``mass_positions`` (2,)
    = (xi1, xi2), ``mass_velocities`` (2,). Action: (1,) servo target for xi1 in [-1.7, 1.7].
    Reward in [0, 1]: ``tolerance(d, bounds=(target - tolerance, target + tolerance),
    margin=1, sigmoid="gaussian", value_at_margin=0.1)`` (defaults: target 8, tolerance 0.05).
    Termination: contact (d <= R1 + R2) with discount 0; else the 60 s time limit. The default
    start displaces each sphere by uniform(-0.25, 0.25), so the initial error is up to +-0.5.
    """

    def __init__(
        self,
        target: float = 8.0,
        tolerance: float = 0.05,
        random=None,
        noise: float = 0.25,
        initial_separation: float | None = None,
    ) -> None:
        if not (np.isfinite(target) and target > 0):
            raise ValueError(f"target must be a positive separation, got {target!r}")
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance must be >= 0, got {tolerance!r}")
        super().__init__(random=random, noise=noise, initial_separation=initial_separation)
        self.target = float(target)
        self.tolerance = float(tolerance)

    def get_observation(self, physics: base.HydroPhysics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        for key, value in super().get_observation(physics).items():
            obs[key] = value
            if key == "separation":
                obs["separation_error"] = value - self.target
        return obs

    def get_reward(self, physics: base.HydroPhysics) -> float:
        bounds = (self.target - self.tolerance, self.target + self.tolerance)
        return float(
            rewards.tolerance(physics.separation(), bounds=bounds, margin=1.0, value_at_margin=0.1)
        )


def _split(kwargs: dict, names: tuple[str, ...]) -> tuple[dict, dict]:
    task = {k: v for k, v in kwargs.items() if k in names}
    model = {k: v for k, v in kwargs.items() if k not in names}
    return task, model


_SEPARATION_KWARGS = ("target", "noise", "initial_separation", "random")


def _separation_env(
    mode: str,
    target: float,
    time_limit: float,
    environment_kwargs: dict | None,
    kwargs: dict[str, object],
) -> base.HydroEnvironment:
    task_kwargs, model_kwargs = _split(kwargs, _SEPARATION_KWARGS)
    task_kwargs.setdefault("target", target)
    physics = _physics("line", model_kwargs)
    task = Separation(mode, **task_kwargs)
    return base.make_environment(physics, task, time_limit, environment_kwargs)


def attract(
    time_limit: float = base.DEFAULT_TIME_LIMIT,
    environment_kwargs: dict | None = None,
    **kwargs: object,
) -> base.HydroEnvironment:
    """``line-attract``: close the separation from 8 to ``target`` (default 5) without contact.

    Task keywords: ``target``, ``noise`` (0.1), ``initial_separation``, ``random``; any other
    keyword is a model parameter of :func:`mjcf.builder.line`.
    """
    return _separation_env("attract", 5.0, time_limit, environment_kwargs, kwargs)


def repel(
    time_limit: float = base.DEFAULT_TIME_LIMIT,
    environment_kwargs: dict | None = None,
    **kwargs: object,
) -> base.HydroEnvironment:
    """``line-repel``: open the separation from 8 past ``target`` (default 11).

    Task keywords: ``target``, ``noise`` (0.1), ``initial_separation``, ``random``; any other
    keyword is a model parameter of :func:`mjcf.builder.line`.
    """
    return _separation_env("repel", 11.0, time_limit, environment_kwargs, kwargs)


def hold(
    time_limit: float = base.DEFAULT_TIME_LIMIT,
    environment_kwargs: dict | None = None,
    **kwargs: object,
) -> base.HydroEnvironment:
    """``line-hold``: hold the separation at ``target`` (default 8) commanding xi1 only.

    Task keywords: ``target``, ``tolerance`` (0.05), ``noise`` (0.25), ``initial_separation``,
    ``random``; any other keyword is a model parameter of :func:`mjcf.builder.line_compliant`.
    """
    task_kwargs, model_kwargs = _split(kwargs, _SEPARATION_KWARGS + ("tolerance",))
    physics = _physics("line_compliant", model_kwargs)
    task = Hold(**task_kwargs)
    return base.make_environment(physics, task, time_limit, environment_kwargs)


#: Task name (without the domain) -> constructor.
TASKS = {"attract": attract, "repel": repel, "hold": hold}
