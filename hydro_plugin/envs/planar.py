"""Planar task: two spheres free in the plane, both masses commanded along inertial x (Sec. III.B).

``rendezvous`` uses the ``planar`` model (spheres start at (-4, -4) and (4, 4), separation
8 sqrt(2) = 11.31). With no model keyword the shipped MJCF (``mjcf.path("planar")``) is loaded;
any keyword of :func:`mjcf.builder.planar` (``rho``, ``R``, ``m``, ``mu``, ``positions``,
``timestep``, ``integrator``, ``variant``, ``servo_omega``) builds that variant instead.
"""

from __future__ import annotations

import numpy as np
from dm_control.utils import rewards

import mjcf
from hydro_plugin.envs import base
from mjcf import builder

DOMAIN = "planar"


class Rendezvous(base.SphereTask):
    """Bring the spheres together, to within ``target`` (default 5) without touching.

    Observations: ``sphere_positions`` (4,) = (x1, y1, x2, y2), ``sphere_velocities`` (4,),
    ``separation`` (1,) centre distance, ``mass_positions`` (2,) = (xi1, xi2) (both along inertial
    x), ``mass_velocities`` (2,). Action: (2,) servo targets for (xi1, xi2) in [-1.7, 1.7].
    Reward in [0, 1]: ``tolerance(d, bounds=(0, target), margin=d0 - target, sigmoid="gaussian",
    value_at_margin=0.1)`` with d0 the episode's starting separation before noise (11.31), i.e.
    0.1 at the start and 1 once within the target. Termination: contact (d <= R1 + R2 = 4) ends
    the episode with discount 0 (a soft rendezvous: stop short of collision); reaching the target
    does not. Initial state: each coordinate displaced by uniform(-noise, noise), noise 0.1.
    Time limit 60 s.
    """

    def __init__(self, target: float = 5.0, random=None, noise: float = 0.1) -> None:
        if not (np.isfinite(target) and target > 0):
            raise ValueError(f"target must be a positive separation, got {target!r}")
        super().__init__(random=random, noise=noise)
        self.target = float(target)
        self._margin = 1.0

    def initialize_episode(self, physics: base.HydroPhysics) -> None:
        if not self.target > physics.contact_distance():
            raise ValueError(
                f"rendezvous target {self.target:g} is at or inside contact "
                f"(R1 + R2 = {physics.contact_distance():g})"
            )
        super().initialize_episode(physics)
        start = self.start_positions
        self._margin = max(float(np.linalg.norm(start[1] - start[0])) - self.target, 1e-3)

    def get_reward(self, physics: base.HydroPhysics) -> float:
        return float(
            rewards.tolerance(
                physics.separation(),
                bounds=(0.0, self.target),
                margin=self._margin,
                value_at_margin=0.1,
            )
        )


def rendezvous(
    time_limit: float = base.DEFAULT_TIME_LIMIT,
    environment_kwargs: dict | None = None,
    **kwargs: object,
) -> base.HydroEnvironment:
    """``planar-rendezvous``: bring the spheres from 11.3 apart to within ``target`` (5).

    Task keywords: ``target``, ``noise`` (0.1), ``random``; any other keyword is a model
    parameter of :func:`mjcf.builder.planar`.
    """
    task_kwargs = {k: v for k, v in kwargs.items() if k in ("target", "noise", "random")}
    model_kwargs = {k: v for k, v in kwargs.items() if k not in task_kwargs}
    if model_kwargs:
        physics = base.HydroPhysics.from_config(builder.planar(**model_kwargs))
    else:
        physics = base.HydroPhysics.from_xml_path(mjcf.path("planar"))
    task = Rendezvous(**task_kwargs)
    return base.make_environment(physics, task, time_limit, environment_kwargs)


#: Task name (without the domain) -> constructor.
TASKS = {"rendezvous": rendezvous}
