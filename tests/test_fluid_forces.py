"""The fluid force MuJoCo applies, as physics: the exact coupled acceleration of bodies and fluid,
the Euler-Lagrange force of Eq. 3 on a line, conservation of momentum and energy, contact, and a
third sphere joining through the MJCF alone.

The compiled plugin is checked against an explicit solve built from MuJoCo's own mass matrix and
the Python API's fluid terms (:func:`hydro_plugin.state.generalized_terms`), and on the line
against the Lagrangian of Eq. 3 written out here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import kick, without_fluid

import hydro_plugin
import mjcf
from hydro_plugin.state import generalized_terms, linear_momentum, total_energy
from mjcf import builder
from mjcf.swarm import swarm_spec

RHO = 1.3


def three_spheres(integrator: str = "euler") -> mujoco.MjModel:
    config = builder.planar(
        rho=RHO, R=(2.0, 1.5), positions=((-4.0, 0.0), (4.0, 1.0)), integrator=integrator
    )
    spec = builder.build_spec(config)
    builder.add_fluid_sphere(spec, "sphere3", R=1.0, position=(0.0, 7.0), m=5.0)
    return spec.compile()


def actuator_damped(integrator: str) -> mujoco.MjModel:
    """The line model whose first servo adds damping 3 to its joint through a gear of 2 (Euler
    integrates 3 x 2^2 implicitly, as joint damping)."""
    spec = builder.build_spec(builder.line(integrator=integrator))
    spec.actuators[0].damping = [3.0, 0.0, 0.0]
    spec.actuators[0].gear[0] = 2.0
    return spec.compile()


def two_actuators_damped(integrator: str) -> mujoco.MjModel:
    """:func:`actuator_damped` with a second actuator on the same joint, a motor that adds
    damping 5 through a gear of 3 (Euler integrates 3 x 2^2 + 5 x 3^2)."""
    spec = builder.build_spec(builder.line(integrator=integrator))
    spec.actuators[0].damping = [3.0, 0.0, 0.0]
    spec.actuators[0].gear[0] = 2.0
    motor = spec.add_actuator(name="push_xi1", target=spec.actuators[0].target)
    motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
    motor.damping = [5.0, 0.0, 0.0]
    motor.gear[0] = 3.0
    model = spec.compile()
    assert model.jnt_actuatorid[model.actuator_trnid[0, 0]] < -1  # MuJoCo scans the actuators
    return model


MODELS = {
    "line": lambda i: builder.build_model(builder.line(integrator=i)),
    "line_actuator_damped": actuator_damped,
    "line_two_actuators_damped": two_actuators_damped,
    "line_compliant_damped": lambda i: builder.build_model(
        builder.line_compliant(damping=0.7, integrator=i)
    ),
    "perpendicular_lamb": lambda i: builder.build_model(
        builder.perpendicular(damping=0.4, variant="lamb", integrator=i)
    ),
    "three_spheres": three_spheres,
    "swarm8": lambda i: swarm(8, i),  # solved in sphere space (tests/test_sphere_space.py)
}


def swarm(n: int, integrator: str) -> mujoco.MjModel:
    spec = swarm_spec(n)
    spec.option.integrator = builder.INTEGRATORS[integrator]
    return spec.compile()


def random_state(model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
    """A separated state (no contact, no limit) with velocities, controls and applied forces."""
    fluid = hydro_plugin.check(model)
    mujoco.mj_resetData(model, data)
    qpos0 = data.qpos.copy()
    while True:
        data.qpos[:] = qpos0 + rng.uniform(-0.6, 0.6, model.nq)
        mujoco.mj_kinematics(model, data)
        c = data.geom_xpos[fluid.geoms]
        gaps = [
            np.linalg.norm(c[j] - c[i]) / (fluid.radii[i] + fluid.radii[j]) for i, j in fluid.pairs
        ]
        if min(gaps) > 1.05:
            break
    data.qvel[:] = rng.normal(size=model.nv)
    data.ctrl[:] = rng.normal(scale=0.3, size=model.nu)
    data.qfrc_applied[:] = rng.normal(size=model.nv)
    data.xfrc_applied[fluid.bodies[0]] = rng.normal(size=6)


def integrator_acceleration(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The acceleration MuJoCo's integrator applies after mj_forward (no active constraint):
    M^-1 qfrc_smooth for RK4, (M + h D)^-1 qfrc_smooth for Euler's implicit damping."""
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return np.linalg.solve(M + euler_damping(model), data.qfrc_smooth)


def euler_damping(model: mujoco.MjModel) -> np.ndarray:
    """h diag(B): what MuJoCo's Euler adds to M, B the joint damping plus the damping each joint
    inherits from its actuators (actuator_damping times gear squared, summed over the joint's
    actuators)."""
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        return np.zeros((model.nv, model.nv))
    B = model.dof_damping.copy()
    for dof in range(model.nv):
        joint = model.dof_jntid[dof]
        for actuator in range(model.nu):
            trn = model.actuator_trntype[actuator]
            if model.actuator_trnid[actuator, 0] == joint and trn == mujoco.mjtTrn.mjTRN_JOINT:
                B[dof] += model.actuator_damping[actuator] * model.actuator_gear[actuator, 0] ** 2
    return model.opt.timestep * np.diag(B)


def assert_exact_coupled_acceleration(model: mujoco.MjModel, data: mujoco.MjData) -> tuple:
    """The acceleration MuJoCo integrates after mj_forward solves (M_eff + A_q) q'' = f + G_q,
    f every other smooth force (computed here from MuJoCo's own terms and the Python API).
    Returns (A_q, G_q, q'')."""
    A_q, G_q = generalized_terms(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    f = data.qfrc_smooth - data.qfrc_fluid
    expected = np.linalg.solve(M + euler_damping(model) + A_q, f + G_q)
    applied = integrator_acceleration(model, data)
    np.testing.assert_allclose(applied, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
    return A_q, G_q, expected


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("name", list(MODELS))
def test_each_evaluation_is_the_exact_coupled_acceleration(name: str, integrator: str) -> None:
    """MuJoCo integrates q'' solving (M_eff + A_q) q'' = f + G_q, f every other smooth force,
    and its qfrc_fluid is the fluid's generalized force G_q - A_q q''."""
    model = MODELS[name](integrator)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(len(name))
    for _ in range(5):
        random_state(model, data, rng)
        mujoco.mj_forward(model, data)
        assert data.nefc == 0
        A_q, G_q, expected = assert_exact_coupled_acceleration(model, data)
        tau = G_q - A_q @ expected
        np.testing.assert_allclose(data.qfrc_fluid, tau, rtol=1e-10, atol=1e-12 * np.abs(tau).max())
        assert np.abs(tau).max() > 1e-3  # the fluid is doing something


@pytest.mark.parametrize("gravity", [(0.0, 0.0, -9.81), (-3.0, 1.5, 0.0)])
def test_gravity_along_and_across_the_sliders_is_part_of_the_coupled_solve(gravity) -> None:
    """With slide joints only, MuJoCo's bias force is gravity's alone; the exact solve must
    see it whenever gravity is on (the shipped models have none)."""
    model = MODELS["three_spheres"]("euler")
    model.opt.gravity[:] = gravity
    data = mujoco.MjData(model)
    random_state(model, data, np.random.default_rng(5))
    mujoco.mj_forward(model, data)
    assert np.abs(data.qfrc_bias).max() > 0 or gravity[0] == gravity[1] == 0.0
    assert_exact_coupled_acceleration(model, data)


def test_a_control_callback_is_part_of_the_coupled_solve() -> None:
    """Controls set by mjcb_control (as comparisons.mujoco_rollout does) enter f exactly."""
    model = MODELS["line"]("rk4")
    data = mujoco.MjData(model)
    random_state(model, data, np.random.default_rng(4))

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        d.ctrl[:] = 0.3 * np.sin(d.time + np.arange(m.nu)) - 0.2 * d.qpos[: m.nu]

    mujoco.set_mjcb_control(control)
    try:
        mujoco.mj_forward(model, data)
    finally:
        mujoco.set_mjcb_control(None)
    A_q, G_q = generalized_terms(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    expected = np.linalg.solve(M + A_q, data.qfrc_smooth - data.qfrc_fluid + G_q)
    np.testing.assert_allclose(data.qacc, expected, rtol=1e-10)


def test_the_force_on_a_line_is_the_euler_lagrange_force_of_eq_3() -> None:
    """T = 1/2 a1 x1'^2 + 1/2 a2 x2'^2 - N_x x1' x2' (beyond the isolated added masses), with
    a_i = 2 pi rho R_i^3 R1^3 R2^3 / d^6, N_x = 2 pi rho R1^3 R2^3 / d^3, differentiated by hand."""
    R1, R2, rho = 1.5, 2.5, 1.7
    model = builder.build_model(builder.line(rho=rho, R=(R1, R2), x0=(-3.0, 3.5)))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(9)
    x1, x2 = model.joint("x1").dofadr[0], model.joint("x2").dofadr[0]
    for _ in range(5):
        random_state(model, data, rng)
        mujoco.mj_forward(model, data)
        d = data.qpos[model.joint("x2").qposadr[0]] - data.qpos[model.joint("x1").qposadr[0]]
        v1, v2 = data.qvel[x1], data.qvel[x2]
        a = integrator_acceleration(model, data)
        a1, a2 = a[x1], a[x2]
        al1, al2 = (2 * math.pi * rho * R**3 * R1**3 * R2**3 / d**6 for R in (R1, R2))
        N = 2 * math.pi * rho * R1**3 * R2**3 / d**3
        dal1, dal2, dN = -6 * al1 / d, -6 * al2 / d, -3 * N / d
        dd = v2 - v1
        dT_dd = 0.5 * dal1 * v1**2 + 0.5 * dal2 * v2**2 - dN * v1 * v2
        F1 = -(al1 * a1 - N * a2 + dd * (dal1 * v1 - dN * v2)) - dT_dd
        F2 = -(al2 * a2 - N * a1 + dd * (dal2 * v2 - dN * v1)) + dT_dd
        np.testing.assert_allclose(data.qfrc_fluid[[x1, x2]], [F1, F2], rtol=1e-9)
        others = np.setdiff1d(np.arange(model.nv), [x1, x2])
        np.testing.assert_array_equal(data.qfrc_fluid[others], 0.0)  # internal masses


def test_generalized_terms_map_through_the_joints() -> None:
    """In the planar model the sphere joints are the centre coordinates: A_q is A there."""
    model = builder.build_model(builder.planar(rho=RHO, R=(2.0, 1.5)))
    data = kick(model, mujoco.MjData(model))
    A_q, _ = generalized_terms(model, data)
    fluid = hydro_plugin.check(model)
    P = data.geom_xpos[fluid.geoms]
    d = np.linalg.norm(P[1] - P[0])
    e = (P[1] - P[0]) / d
    Nx = 2 * math.pi * RHO * 2.0**3 * 1.5**3 / d**3
    coupling = Nx / 2 * np.eye(2) - 1.5 * Nx * np.outer(e[:2], e[:2])  # N_y across, -N_x along
    spheres = [model.joint(j).dofadr[0] for j in ("x1", "y1", "x2", "y2")]
    np.testing.assert_allclose(A_q[np.ix_(spheres[:2], spheres[2:])], coupling, rtol=1e-12)
    masses = [model.joint("xi1").dofadr[0], model.joint("xi2").dofadr[0]]
    np.testing.assert_array_equal(A_q[:, masses], 0.0)  # internal masses do not move the fluid


def test_spheres_collide_through_contact_and_bounce() -> None:
    """Driven together, the spheres meet in MuJoCo contact, never pass, and come apart again;
    momentum is conserved through it and the forces stay finite."""
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    data.qvel[model.joint("x1").dofadr[0]] = 1.0
    data.qvel[model.joint("x2").dofadr[0]] = -1.0
    contact = 4.0  # R1 + R2
    x1, x2 = model.joint("x1").qposadr[0], model.joint("x2").qposadr[0]
    p0 = linear_momentum(model, data)
    separations = []
    for _ in range(8000):  # 4 s: they meet at t ~ 2
        mujoco.mj_step(model, data)
        separations.append(data.qpos[x2] - data.qpos[x1])
        assert np.all(np.isfinite(data.qfrc_fluid))
    np.testing.assert_allclose(linear_momentum(model, data), p0, atol=1e-6)
    separations = np.array(separations)
    assert separations.min() > 0.97 * contact  # soft contact overlaps a little, never passes
    assert separations.min() < 1.001 * contact  # they did touch
    assert separations[-1] > separations.min() + 0.1  # and came apart


def test_a_third_sphere_added_with_the_builder_joins_the_fluid() -> None:
    model = three_spheres()
    fluid = hydro_plugin.check(model)
    assert [s.name for s in fluid.spheres] == ["sphere1", "sphere2", "sphere3"]
    assert fluid.spheres[2].R == 1.0 and fluid.spheres[2].shell_mass == pytest.approx(5.0)
    y3 = model.joint("y_sphere3").dofadr[0]
    data = mujoco.MjData(model)
    data.qvel[y3] = -0.5
    p0 = linear_momentum(model, data)
    for _ in range(2000):
        mujoco.mj_step(model, data)
    # Euler is first order in momentum too (5e-6 drift measured on |p| = 3)
    np.testing.assert_allclose(linear_momentum(model, data), p0, atol=2e-5)
    # only the fluid carries sphere3's motion to the others (nothing else touches them)
    bare = mujoco.MjModel.from_xml_string(without_fluid(builder_xml_of_three_spheres()))
    bare_data = mujoco.MjData(bare)
    bare_data.qvel[y3] = -0.5
    for _ in range(2000):
        mujoco.mj_step(bare, bare_data)
    others = [model.joint(j).qposadr[0] for j in ("x1", "y1", "x2", "y2")]
    np.testing.assert_array_equal(bare_data.qpos[others], bare.qpos0[others])
    assert np.abs(data.qpos[others] - model.qpos0[others]).max() > 1e-4


def builder_xml_of_three_spheres() -> str:
    spec = builder.build_spec(
        builder.planar(rho=RHO, R=(2.0, 1.5), positions=((-4.0, 0.0), (4.0, 1.0)))
    )
    builder.add_fluid_sphere(spec, "sphere3", R=1.0, position=(0.0, 7.0), m=5.0)
    return spec.to_xml()


def test_energy_is_conserved_with_a_released_compliant_mass() -> None:
    """Undamped line_compliant under RK4 with no actuation: T (bodies and fluid) + spring energy
    is constant to integration accuracy, while energy moves between the spheres and the fluid."""
    model = builder.build_model(builder.line_compliant(integrator="rk4", k=45.0))
    model.actuator_gainprm[:] = 0.0  # the servo off: nothing does work on the system
    model.actuator_biasprm[:] = 0.0
    data = mujoco.MjData(model)
    data.qpos[model.joint("xi2").qposadr[0]] = 0.8
    E0 = total_energy(model, data)
    energies, spring = [], []
    for _ in range(4000):  # 2 s, two periods of the spring
        mujoco.mj_step(model, data)
        energies.append(total_energy(model, data))
        spring.append(0.5 * 45.0 * data.qpos[model.joint("xi2").qposadr[0]] ** 2)
    assert np.ptp(spring) > 0.5 * E0  # energy does move around
    assert np.abs(np.array(energies) - E0).max() < 1e-9 * E0


def test_actuator_damping_is_integrated_exactly_so_a_model_may_set_it() -> None:
    """An actuator's damping is a damper force on its joint that MuJoCo's Euler integrates
    implicitly (it adds h times it to M); the coupled solve forms the same matrix, so the
    integrated acceleration is still the exact coupled one."""
    xml = mjcf.path("line").read_text()
    xml = xml.replace('<general name="servo_xi1"', '<general name="servo_xi1" damping="50"')
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.actuator_damping[0] == 50.0
    hydro_plugin.check(model)
    data = mujoco.MjData(model)
    random_state(model, data, np.random.default_rng(3))
    mujoco.mj_forward(model, data)
    A_q, G_q = generalized_terms(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    expected = np.linalg.solve(
        M + euler_damping(model) + A_q, data.qfrc_smooth - data.qfrc_fluid + G_q
    )
    before = data.qvel.copy()
    mujoco.mj_step(model, data)  # Euler: q' <- q' + h q''
    integrated = (data.qvel - before) / model.opt.timestep
    np.testing.assert_allclose(integrated, expected, rtol=1e-8, atol=1e-9 * np.abs(expected).max())
