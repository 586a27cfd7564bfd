"""The ballast (mjcf.schema) only splits the fluid's inertia between MuJoCo's bodies and the
plugin: MuJoCo carries its body_mass, the plugin the rest of the fluid's inertia. An edit of a
ballast's mass between steps moves inertia from one side to the other, and must leave the
motion as it was (the plugin reads the ballast's mass at every evaluation)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import kick, trajectory

from mjcf import builder
from mjcf.swarm import swarm_spec


def _ballasts(model: mujoco.MjModel) -> list[int]:
    """Tagged bodies without geoms: the ballasts."""
    return [
        b for b in range(model.nbody) if model.body_plugin[b] >= 0 and model.body_geomnum[b] == 0
    ]


def _spec(case: str) -> mujoco.MjSpec:
    if case == "swarm":  # free spheres, solved in sphere space
        return swarm_spec(4)
    return builder.build_spec(builder.line_compliant(integrator=case))


@pytest.mark.parametrize("case", ["euler", "rk4", "swarm"])
def test_a_ballast_edited_between_steps_leaves_the_motion(case: str) -> None:
    spec = _spec(case)
    runs, inertia = [], []
    for edit in (False, True):
        model = spec.compile()
        ballasts = _ballasts(model)
        assert ballasts, "the builder gives every sphere a ballast"
        data = kick(model, mujoco.MjData(model))
        first = trajectory(model, 50, data)
        if edit:
            model.body_mass[ballasts] *= 0.3
            mujoco.mj_setConst(model, mujoco.MjData(model))
        rest = trajectory(model, 150, data)
        mujoco.mj_forward(model, data)
        inertia.append(data.M.copy())
        runs.append(np.concatenate([first, rest]))
    assert np.abs(inertia[0] - inertia[1]).max() > 0.1  # MuJoCo carries less after the edit
    scale = np.abs(runs[0]).max()
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-11 * scale)
