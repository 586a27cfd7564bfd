"""hydro_plugin.envs.base.without_fluid: the same task on the same mechanism in vacuum.

In vacuum nothing couples the spheres: a stroke of the internal mass in sphere 1 leaves sphere 2
exactly where it was (the fluid's coupling is the only interaction of the paper's line model),
while with the fluid sphere 2 moves.
"""

from __future__ import annotations

import numpy as np
import pytest

from hydro_plugin import envs
from hydro_plugin.envs import base


def _stroke_xi1(env) -> base.HydroPhysics:
    """Reset with no noise and stroke xi1 only (xi2 held at 0) for 30 control steps."""
    env.reset()
    for k in range(30):
        env.step(np.array([1.2 * np.sin(0.3 * k), 0.0]))
    return env.physics


def test_without_fluid_uncouples_the_spheres_and_keeps_the_task():
    fluid = envs.load("line-attract", {"random": 0, "noise": 0.0})
    vacuum = base.without_fluid(envs.load("line-attract", {"random": 0, "noise": 0.0}))
    assert vacuum.physics.model.nplugin == 0 and fluid.physics.model.nplugin == 1
    assert vacuum.control_timestep() == fluid.control_timestep()
    np.testing.assert_array_equal(vacuum.physics.model.body_mass, fluid.physics.model.body_mass)
    x2 = {}
    for key, env in (("fluid", fluid), ("vacuum", vacuum)):
        physics = _stroke_xi1(env)
        x2[key] = physics.data.qpos[physics.model.joint("x2").qposadr[0]]
    x2_start = fluid.task.start_positions[1, 0]
    assert x2["vacuum"] == pytest.approx(x2_start, abs=1e-12)
    assert abs(x2["fluid"] - x2_start) > 1e-4
    # the bookkeeping (separation, contact) still works on the vacuum physics
    assert vacuum.physics.separation() > vacuum.physics.contact_distance()


def test_without_fluid_refuses_a_physics_not_built_from_mjcf():
    env = envs.load("line-hold", {"random": 0})
    physics = base.HydroPhysics.from_model(env.physics.model)
    with pytest.raises(ValueError, match="from_xml_path"):
        base.without_fluid(base.make_environment(physics, env.task))
