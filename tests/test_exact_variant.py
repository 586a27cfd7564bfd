"""The ``exact`` coefficient variant in the plugin (issue 11): the converged ideal-flow inertia of
two spheres, per step.

Checked against the independent N-sphere multipole solver (:func:`hydro_plugin.exact.added_mass`,
which shares nothing with the tabulated pair coefficients the kernel evaluates), and as physics:
the exact coupled acceleration in each evaluation, and energy conserved by free motion (which
holds only if the forces are the derivatives of the tabulated energy).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import hydro_plugin
from hydro_plugin import exact
from hydro_plugin.state import fluid_terms, generalized_terms, total_energy
from mjcf import builder


def planar_exact(**kwargs: object) -> mujoco.MjModel:
    config = builder.planar(variant="exact", R=(2.0, 1.0), **kwargs)
    return builder.build_model(config)


@pytest.mark.parametrize("offset", [(0.3, 0.0), (-0.9, 1.1), (-2.9, -0.2)])
def test_the_plugins_exact_inertia_is_the_multipole_solution(offset: tuple) -> None:
    model = planar_exact()
    data = mujoco.MjData(model)
    fluid = hydro_plugin.check(model)
    data.qpos[[0, 2]] += offset  # sphere 1's x and y: from far apart to a gap of 1e-2
    _, _, A, _ = fluid_terms(model, data)
    centres = data.geom_xpos[fluid.geoms]
    gap = np.linalg.norm(centres[1] - centres[0]) - fluid.radii.sum()
    assert gap > 0
    solution = exact.added_mass(centres, fluid.radii, fluid.rho)
    total = A + np.diag(np.repeat(fluid.ballasts, 3))  # the plugin's share plus MuJoCo's
    np.testing.assert_allclose(total, solution.A, rtol=0, atol=1e-8 * np.abs(solution.A).max())


def test_each_exact_evaluation_is_the_coupled_acceleration() -> None:
    model = planar_exact()
    data = mujoco.MjData(model)
    data.qvel[:] = np.linspace(0.4, -0.3, model.nv)
    data.ctrl[:] = 0.2
    mujoco.mj_forward(model, data)
    A_q, G_q = generalized_terms(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    expected = np.linalg.solve(M + A_q, data.qfrc_smooth - data.qfrc_fluid + G_q)
    applied = np.linalg.solve(M, data.qfrc_smooth)  # Euler without implicit damping
    np.testing.assert_allclose(applied, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


def test_free_motion_conserves_energy_with_exact_coefficients() -> None:
    """Undriven (servos removed), sphere 1 coasts past sphere 2 within a fifth of a radius;
    RK4 at a small step."""
    config = builder.planar(variant="exact", R=(2.0, 1.0), integrator="rk4", timestep=1e-3)
    spec = builder.build_spec(config)
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qvel[[0, 1]] = [2.4, 1.75]  # x1', y1': aimed just past sphere 2
    mujoco.mj_forward(model, data)
    fluid = hydro_plugin.check(model)
    e0, worst, closest = total_energy(model, data), 0.0, np.inf
    for _ in range(3000):
        mujoco.mj_step(model, data)
        worst = max(worst, abs(total_energy(model, data) - e0))
        c = data.geom_xpos[fluid.geoms]
        closest = min(closest, np.linalg.norm(c[1] - c[0]) - fluid.radii.sum())
    assert 0 < closest < 0.3  # deep in the near field, no contact
    assert worst < 1e-10 * e0, worst / e0


@pytest.mark.filterwarnings("ignore:fluid plugin:RuntimeWarning")  # init warns what compile refuses
def test_exact_takes_the_many_body_solve_for_three_spheres_and_refuses_a_bad_tolerance() -> None:
    """Three spheres: the many-body solve at a degree L chosen at qpos0, with the near field
    of its three pairs (tests/test_exact_manybody_plugin.py and tests/test_near_field.py check
    its physics)."""
    spec = builder.build_spec(builder.planar(variant="exact"))
    builder.add_fluid_sphere(spec, "sphere3", R=1.0, position=(0.0, 7.0), m=1.0)
    fluid = hydro_plugin.check(spec.compile())
    near = fluid.exact_table()
    assert fluid.degree > 1 and tuple(near[:3]) == (fluid.degree, 3, 3)
    spec = builder.build_spec(builder.planar(variant="exact"))
    spec.plugins[0].config = {**spec.plugins[0].config, "tolerance": "0.5"}
    with pytest.raises(ValueError, match="'tolerance' must be"):
        spec.compile()


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_a_radius_edited_between_steps_is_followed_or_refused(variant: str) -> None:
    """The paper's coefficients are formulas of R, so a radius edited between steps is simply
    followed (the run equals one made after the edit). Variant exact tabulates its pair's
    coefficients for the radii at init: there the edit is refused by name, not run with the
    old table."""
    model = builder.build_model(builder.planar(variant=variant, R=(2.0, 1.0)))
    shell = model.body_geomadr[model.body("sphere2").id]
    data = mujoco.MjData(model)
    data.qvel[:] = 0.1
    mujoco.mj_step(model, data, 5)
    model.geom_size[shell, 0] = 1.2
    if variant == "exact":
        with pytest.raises(mujoco.FatalError, match="fluid sphere 'sphere2' has another radius"):
            mujoco.mj_step(model, data)
        return
    fresh = mujoco.MjData(model)
    fresh.time, fresh.qpos[:], fresh.qvel[:] = data.time, data.qpos, data.qvel
    for d in (data, fresh):
        mujoco.mj_step(model, d, 20)
    np.testing.assert_array_equal(data.qpos, fresh.qpos)


ONE_SPHERE = """
<mujoco>
  <option gravity="0 0 0" timestep="0.001"/>
  <extension><plugin plugin="coupled_spheres.fluid"><instance name="fluid">
    <config key="density" value="{rho}"/><config key="variant" value="{variant}"/>
    <config key="bodymass" value="shell"/>
  </instance></plugin></extension>
  <worldbody>
    <body name="ball"><freejoint/><geom size="{R}" mass="{m}"/><plugin instance="fluid"/></body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_one_sphere_alone_has_the_isolated_added_mass_in_every_variant(variant: str) -> None:
    """A sphere alone in the unbounded fluid: its exact added mass is (2/3) pi rho R^3 in every
    direction (Lamb, Sec. 92), so a force F gives q'' = F / (m + (2/3) pi rho R^3), for `exact` as
    for `paper` (a model whose sphere count varies must not be refused at N = 1)."""
    rho, R, m = 1.3, 0.7, 2.0
    model = mujoco.MjModel.from_xml_string(ONE_SPHERE.format(rho=rho, R=R, m=m, variant=variant))
    data = mujoco.MjData(model)
    force = np.array([0.3, -1.1, 0.5])
    data.xfrc_applied[model.body("ball").id, :3] = force
    data.qvel[:3] = [0.2, 0.1, -0.4]
    mujoco.mj_forward(model, data)
    added = 2.0 / 3.0 * np.pi * rho * R**3
    np.testing.assert_allclose(data.qacc[:3], force / (m + added), rtol=1e-12)
