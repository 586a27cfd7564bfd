"""dm_control environments of the coupled spheres, in the spirit of ``dm_control.suite``.

    from hydro_plugin import envs
    env = envs.load("line-attract", task_kwargs={"random": 0})
    timestep = env.reset()
    while not timestep.last():
        timestep = env.step(policy(timestep.observation))
    env.close()  # frees the physics and removes its fluid plugin

Tasks (``TASK_NAMES``; ``ALL_TASKS`` holds the same as (domain, task) pairs):

- ``line-attract`` / ``line-repel`` (:mod:`hydro_plugin.envs.line`): ``line`` model, both masses
  commanded; close the separation from 8 to 5 / open it past 11.
- ``line-hold`` (:mod:`hydro_plugin.envs.line`): ``line_compliant`` model, xi1 commanded, xi2 on
  its spring; hold the separation at 8.
- ``planar-rendezvous`` (:mod:`hydro_plugin.envs.planar`): ``planar`` model from (-4, -4), (4, 4);
  bring the spheres to within 5 of each other.
- ``swimmer3-swim`` (:mod:`hydro_plugin.envs.swimmer3`): ``mjcf/swimmer3.xml``, three spheres
  on a line, two stroke joints commanded; rewarded for the centre's velocity along +x.

Each task's docstring gives its observation and action specs, reward and termination; the shared
conventions (action = servo target, initial state, contact termination, stepping with a full
``mj_step`` after the action is set) are in
:mod:`hydro_plugin.envs.base`. ``task_kwargs`` go to the task constructor (task keywords such as
``target``, ``noise``, ``random``, ``time_limit``, or any :mod:`mjcf.builder` model parameter,
e.g. ``rho=2.0``); ``environment_kwargs`` go to ``dm_control.rl.control.Environment``
(``n_sub_steps`` or ``control_timestep`` (default 0.01 s), ``time_limit`` (default 60 s),
``flat_observation``).
"""

from __future__ import annotations

from dm_control.rl import control

from hydro_plugin.envs import line, planar, swimmer3
from hydro_plugin.envs.base import HydroEnvironment, HydroPhysics, SphereTask

_DOMAINS = {line.DOMAIN: line, planar.DOMAIN: planar, swimmer3.DOMAIN: swimmer3}

#: (domain, task) pairs, as ``dm_control.suite.ALL_TASKS``.
ALL_TASKS: tuple[tuple[str, str], ...] = tuple(
    (domain, task) for domain, module in _DOMAINS.items() for task in module.TASKS
)
#: Task names accepted by :func:`load`: ``"<domain>-<task>"``.
TASK_NAMES: tuple[str, ...] = tuple(f"{domain}-{task}" for domain, task in ALL_TASKS)


def load(
    task_name: str, task_kwargs: dict | None = None, environment_kwargs: dict | None = None
) -> control.Environment:
    """The environment of task `task_name` (one of :data:`TASK_NAMES`).

    Raises ValueError, listing the available tasks, for an unknown name.
    """
    if not isinstance(task_name, str) or task_name not in TASK_NAMES:
        raise ValueError(f"unknown task {task_name!r}; available tasks: {', '.join(TASK_NAMES)}")
    domain, task = task_name.split("-", 1)
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    return _DOMAINS[domain].TASKS[task](**kwargs)


__all__ = [
    "ALL_TASKS",
    "TASK_NAMES",
    "HydroEnvironment",
    "HydroPhysics",
    "SphereTask",
    "load",
]
