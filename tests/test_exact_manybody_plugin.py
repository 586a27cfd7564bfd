"""The ``exact`` variant with three or more spheres in the engine plugin (issue 11): the many-body
multipole solve (kernel.manybody) per step, at the degree L chosen at qpos0.

Checked as physics: each evaluation is the exact coupled acceleration of bodies and fluid (from
MuJoCo's own mass matrix and the Python API's fluid terms); the fluid inertia is the independent
numpy multipole solution (:func:`hydro_plugin.exact.added_mass`, adaptive in L); a released
compliant run conserves the total energy (which holds only if the forces are the derivatives of
the energy of the inertia used); and in MuJoCo's own dynamics the coupling of the two outer
spheres of a line is screened by the middle one, against the two-sphere ``exact`` model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import assert_coupled_acceleration

import hydro_plugin
from hydro_plugin import exact
from hydro_plugin.state import generalized_inertia, total_energy
from mjcf.spring_spheres import spring_spheres_xml

RHO = 1.0
SPACING = 2.5  # centre distance in radii (R = 1), the three-sphere configurations
LINE = ((0.0, 0.0), (SPACING, 0.0), (2 * SPACING, 0.0))
TRIANGLE = ((0.0, 0.0), (SPACING, 0.0), (SPACING / 2, SPACING * math.sqrt(3) / 2))


def model_xml(
    centres,
    tolerance: float,
    variant: str = "exact",
    stiffness: float = 0.0,
    fixed: tuple[int, ...] = (),
    axes: str = "xy",
    integrator: str = "RK4",
) -> str:
    """Unit spheres (shell mass 2) at `centres` in the plane on slide joints along `axes` with
    springs of `stiffness`; the spheres in `fixed` are welded to the world (still in the fluid)."""
    return spring_spheres_xml(
        centres, variant, tolerance, rho=RHO, axes=axes, stiffness=stiffness, fixed=fixed,
        integrator=integrator, timestep=2e-3,
    )  # fmt: skip


def model(centres, tolerance: float, **kwargs) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(model_xml(centres, tolerance, **kwargs))


@pytest.mark.parametrize("centres", [LINE, TRIANGLE], ids=["line", "triangle"])
@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")  # (the test measures A)
def test_each_evaluation_is_the_exact_coupled_acceleration(centres) -> None:
    """After mj_forward, MuJoCo integrates q'' solving (M + A_q) q'' = f + G_q with the
    many-body A_q, G_q (Python API), f every other smooth force; qfrc_fluid is G_q - A_q q''."""
    m = model(centres, 1e-6, stiffness=3.0)
    fluid = hydro_plugin.check(m)
    assert fluid.degree >= 3  # the many-body solve, not pairwise sums
    assert_coupled_acceleration(m, mujoco.MjData(m), seed=1)


@pytest.mark.parametrize("centres", [LINE, TRIANGLE], ids=["line", "triangle"])
@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")  # (the test measures A)
def test_generalized_inertia_is_the_multipole_solution(centres) -> None:
    """The sphere block of generalized_inertia minus MuJoCo's M is the converged N-sphere A
    (numpy solver, adaptive in L to 1e-10) to 1e-6 of its largest entry, at qpos0 and at a
    configuration closer together than qpos0 (d = 2.3 R at the closest)."""
    m = model(centres, 1e-8)
    fluid = hydro_plugin.check(m)
    d = mujoco.MjData(m)
    for shift in (0.0, 0.2):
        d.qpos[:] = 0.0
        d.qpos[0] = shift  # sphere 0 towards sphere 1
        inertia = generalized_inertia(m, d)  # runs MuJoCo's kinematics and mass matrix
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        fluid_block = inertia - M
        solution = exact.added_mass(d.geom_xpos[fluid.geoms], fluid.radii, RHO, tol=1e-10)
        planar = np.array([3 * s + k for s in range(3) for k in range(2)])  # x, y of each
        reference = solution.A[np.ix_(planar, planar)]
        error = np.abs(fluid_block - reference).max() / np.abs(reference).max()
        print(f"L = {fluid.degree}, shift {shift}: error of A {error:.1e}")
        assert error < 1e-6, (shift, error)


@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")  # (the test measures A)
def test_released_compliant_run_conserves_energy() -> None:
    """Three spheres on springs, released from a displaced state at rest: the total energy of
    bodies, fluid and springs stays constant (RK4, h = 2e-3, 300 steps, about two fifths of a
    period) to 1e-9 of itself, as with the paper's coefficients in the same run."""
    drifts = {}
    for variant in ("exact", "paper"):
        m = model(LINE, 1e-6, variant=variant, stiffness=3.0)
        d = mujoco.MjData(m)
        d.qpos[:] = [0.3, 0.1, -0.2, 0.15, 0.1, -0.25]
        mujoco.mj_forward(m, d)
        e0, worst = total_energy(m, d), 0.0
        for step in range(300):
            mujoco.mj_step(m, d)
            if step % 10 == 9:
                worst = max(worst, abs(total_energy(m, d) - e0))
        assert np.abs(d.qvel).max() > 0.1  # it moved
        drifts[variant] = worst / e0
    print("energy drift / E0:", drifts)
    assert drifts["exact"] < 1e-9, drifts
    assert drifts["exact"] < 10 * drifts["paper"] + 1e-12, drifts


def measured_fluid_block(m: mujoco.MjModel) -> np.ndarray:
    """The fluid's generalized inertia as MuJoCo's dynamics shows it: from rest at qpos0, a unit
    force on each dof in turn gives the columns of (M + A_q)^-1 as d.qacc; invert, less M."""
    d = mujoco.MjData(m)
    columns = []
    for k in range(m.nv):
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[k] = 1.0
        mujoco.mj_forward(m, d)
        columns.append(d.qacc.copy())
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return np.linalg.inv(np.array(columns).T) - M


def test_the_middle_sphere_screens_the_outer_coupling_in_mujocos_run() -> None:
    """Three spheres on a line at 2.5 radii, the middle one held: the outer spheres' coupling
    along the line, measured from MuJoCo's accelerations, is about 30 % smaller in magnitude
    than the two spheres' alone (the issue's example; docs/exact.md: -0.0082 against -0.0120
    rho V), and both agree with the independent solver."""
    volume = 4.0 / 3.0 * math.pi
    three = measured_fluid_block(model(LINE, 1e-8, fixed=(1,), axes="x"))
    two = measured_fluid_block(model((LINE[0], LINE[2]), 1e-8, axes="x"))
    many, pairwise = three[0, 1] / (RHO * volume), two[0, 1] / (RHO * volume)
    centres = np.array([[x, y, 0.0] for x, y in LINE])
    solution = exact.added_mass(centres, np.ones(3), RHO, tol=1e-10)
    assert many == pytest.approx(solution.A[0, 6] / (RHO * volume), rel=1e-5)
    pair = exact.pair_excess(1.0, 1.0, 2 * SPACING, rho=RHO)
    assert pairwise == pytest.approx(pair.C_x / (RHO * volume), rel=1e-5)
    screening = 1.0 - many / pairwise
    print(f"outer coupling {many:.6f} rho V, pairwise {pairwise:.6f}: screened {screening:.1%}")
    assert 0.25 < screening < 0.35, (many, pairwise)


def test_too_close_for_the_degree_fails_with_a_message() -> None:
    """L is fixed at qpos0 (tolerance 1e-4: L = 6 at 2.5 R); pushed into contact (d = 1.8 R,
    within the allowed overlap), the solve at that degree stops converging and the step says
    so, naming the two spheres, rather than returning an unconverged inertia."""
    m = model(LINE, 1e-4)
    d = mujoco.MjData(m)
    d.qpos[0] = 0.7
    named = "did not converge with fluid spheres 's0' and 's1'"
    with pytest.raises(mujoco.FatalError, match=named):
        mujoco.mj_forward(m, d)


def test_the_degree_is_chosen_at_the_kinematics_of_qpos0() -> None:
    """qpos0_centres (read from the body tree, no mjData) is where mj_kinematics puts the
    sphere centres at qpos0, for hinge, ball, free and nested bodies with rotated frames."""
    from hydro_plugin.declaration import ModelView
    from hydro_plugin.manybody_degree import qpos0_centres

    xml = model_xml(LINE, 1e-6).replace(
        "<worldbody>",
        """<worldbody>
        <body name="arm" pos="1 -9 0.5" euler="10 20 30">
          <joint type="hinge" axis="0 0 1" ref="0.3"/>
          <geom type="capsule" size="0.1 1" mass="1"/>
          <body name="h" pos="0.5 3 0" euler="0 40 0"><joint type="ball"/><plugin instance="fluid"/>
            <geom type="sphere" size="0.7" pos="1 0.2 0" mass="1" contype="0" conaffinity="0"/>
          </body>
        </body>
        <body name="f" pos="-3 5 1" quat="0.9 0.1 0.3 0.2"><freejoint/><plugin instance="fluid"/>
          <geom type="sphere" size="0.5" pos="0.3 0 0.1" mass="1" contype="0" conaffinity="0"/>
        </body>""",
    )
    m = mujoco.MjModel.from_xml_string(xml)
    fluid = hydro_plugin.check(m)
    assert len(fluid.spheres) == 5 and fluid.degree > 1
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    centres = qpos0_centres(ModelView(m._address), list(fluid.geoms))
    np.testing.assert_allclose(centres, d.geom_xpos[fluid.geoms], atol=1e-12)
