"""The general mechanism reference (comparisons.mechanism): properties of its physics.

Each test states what the Lagrangian ``L = T_bodies + T_fluid - V`` of any mechanism of fluid
spheres (Dear, Kelly, Choset, Eqs. 3, 9, 12 superposed) implies: agreement with the two-sphere
reference on the paper's models, conservation laws, the isolated-sphere limit and the geometric
phase of a three-sphere stroke.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import mujoco
import numpy as np
import pytest

import hydro_plugin  # noqa: F401  (registers the fluid plugin)
import mjcf
from comparisons import reference
from comparisons.inputs import Sinusoid
from comparisons.mechanism import (
    Mechanism,
    angular_momentum,
    energy,
    examples,
    momentum,
    simulate,
    zero_impulse_displacement,
    zero_momentum_rate,
)
from comparisons.mechanism.fluid import added_mass_matrix
from comparisons.systems import reference_positions, reference_system
from hydro_plugin import declaration
from mjcf import paper
from mjcf.fluid import declare_fluid, tag_fluid_sphere


# ------------------------------------------------------------ 1. the two-sphere reference
def _reference_with_shells(model: mujoco.MjModel, system: reference.ReferenceSystem):
    """`system` with the shell masses the model declares (a massless shell is a floor mass)."""
    shells = [s.shell_mass for s in declaration.read(model).spheres]
    pairs = zip(system.spheres, shells, strict=True)
    spheres = tuple(dataclasses.replace(s, m=m) for s, m in pairs)
    return dataclasses.replace(system, spheres=spheres)


def _free_start(mech: Mechanism, system, sol, k: int = 0) -> tuple[list, list]:
    """The reference's sample `k` in the mechanism's free coordinates (joint names x1, y1,
    xi1/eta1, ... of mjcf.builder)."""
    values = {}
    for i, sph in enumerate(system.spheres):
        for c, axis in enumerate("xy"[: system.dim]):
            values[f"{axis}{i + 1}"] = (sol.p[k, i, c], sol.v[k, i, c])
        mass = "xi" if sph.mass.axis == (1.0, 0.0) else "eta"
        values[f"{mass}{i + 1}"] = (sol.s[k, i], sol.s_dot[k, i])
    return [values[n][0] for n in mech.free_names], [values[n][1] for n in mech.free_names]


@pytest.mark.parametrize(
    "name, inputs",
    [
        ("line_compliant", {"xi1": Sinusoid(1.0, 3.2)}),  # Fig. 5's first stage, xi2 compliant
        ("planar", {"xi1": Sinusoid(1.0, 4.0), "xi2": Sinusoid(-1.0, 4.0)}),  # Fig. 10
        ("perpendicular", {"eta1": Sinusoid(1.0, 1.5)}),  # Fig. 8, eta2 compliant
    ],
)
def test_paper_models_match_the_two_sphere_reference(name: str, inputs) -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.path(name)))
    config = paper.PAPER_MODELS[name]()
    system = _reference_with_shells(model, reference_system(config, inputs))
    t = np.linspace(0.0, 4.0, 41)
    sol = reference.integrate(system, t, p0=reference_positions(config))
    mech = Mechanism.from_model(model, prescribed=inputs)  # commanded masses are rheonomic
    run = simulate(mech, *_free_start(mech, system, sol), t)
    dim = system.dim
    err = np.abs(run.centres[:, :, :dim] - sol.p).max()
    print(f"{name}: max centre difference {err:.3g}")
    assert err <= 1e-8
    assert np.all(run.centres[:, :, dim:] == 0.0)
    assert np.ptp(run.centres[:, 1, 0]) > 1e-3  # the driven system does move the other sphere


def test_undriven_servos_are_springs_of_the_reference() -> None:
    """At ctrl = 0 a position servo (gain, bias 0, -gain, b2) is a spring k = gain with
    damping c = -b2: the line model with both masses free matches the reference's compliant
    masses over a second, from a moving start."""
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line")))
    gain, b2 = float(model.actuator_gainprm[0, 0]), float(model.actuator_biasprm[0, 2])
    spring = reference.InternalMass(mu=5.0, k=gain, c=-b2)
    spheres = tuple(reference.Sphere(R=2.0, m=0.0, mass=spring) for _ in range(2))
    system = _reference_with_shells(model, reference.ReferenceSystem(1.0, spheres, planar=False))
    y0 = np.array([-4.0, 4.0, 0.02, -0.01, 0.3, -0.1, 0.0, 0.5])  # x1 x2 s1 s2, rates
    t = np.linspace(0.0, 1.0, 11)
    sol = reference.integrate(system, t, state0=y0)
    mech = Mechanism.from_model(model)
    assert mech.free_names == ("x1", "xi1", "x2", "xi2")
    run = simulate(mech, y0[[0, 2, 1, 3]], y0[[4, 6, 5, 7]], t)
    err = np.abs(run.centres[:, :, 0] - sol.p[:, :, 0]).max()
    print(f"line, servos at ctrl = 0: max centre difference {err:.3g}")
    assert err <= 1e-8


def test_a_ballast_mass_is_not_physics() -> None:
    """A tagged body without geoms is ballast (mjcf.schema): the dynamics depends on rho and R
    alone, whatever mass the ballast holds."""
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("line")))
    ballast = [
        b for b in range(model.nbody) if model.body_plugin[b] >= 0 and not model.body_geomnum[b]
    ]
    if not ballast:
        pytest.skip("the shipped line model has no ballast bodies")
    q, qdot = np.array([-4.0, 0.1, 4.0, -0.2]), np.array([0.3, -0.5, 0.2, 0.4])
    before = energy(Mechanism.from_model(model), q, qdot)
    model.body_mass[ballast] *= 3.0
    assert energy(Mechanism.from_model(model), q, qdot) == pytest.approx(before, rel=1e-15)
    # Eq. 3 + Eq. 5 with R = 2, d = 8, rho = 1, mu = 5 (the shells' 1e-9 are below rel)
    v1, v2 = qdot[0], qdot[2]
    M = 2 / 3 * math.pi * 8 * (1 + 3 * 64 / 8**6)
    N = 2 * math.pi * 64 / 8**3
    T = (
        0.5 * M * (v1**2 + v2**2)
        - N * v1 * v2
        + 0.5 * 5 * ((v1 + qdot[1]) ** 2 + (v2 + qdot[3]) ** 2)
    )
    assert before == pytest.approx(T, rel=1e-8)


# ------------------------------------------------------------ the pair coefficients
def test_pair_blocks_are_eqs_3_and_9_held_at_contact() -> None:
    rho, R1, R2, d = 1.3, 1.0, 2.0, 5.0
    a1, a2 = (2 / 3 * math.pi * rho * R**3 for R in (R1, R2))
    k6 = R1**3 * R2**3
    nx = 2 * math.pi * rho * k6 / d**3
    for variant, across in (("paper", 3.0), ("lamb", 0.75)):
        A = added_mass_matrix(np.array([[0, 0, 0], [d, 0, 0]]), [R1, R2], rho, variant)
        assert A[0, 0] == pytest.approx(a1 * (1 + 3 * k6 / d**6), rel=1e-14)  # M_1 - m_1
        assert A[3, 3] == pytest.approx(a2 * (1 + 3 * k6 / d**6), rel=1e-14)
        assert A[0, 3] == pytest.approx(-nx, rel=1e-14)  # -N_x
        assert A[1, 4] == A[2, 5] == pytest.approx(nx / 2, rel=1e-14)  # +N_y
        assert A[1, 1] == A[2, 2] == pytest.approx(a1 * (1 + across * k6 / d**6), rel=1e-14)
        assert abs(A[0, 1]) + abs(A[0, 4]) < 1e-15
    e = np.array([0.6, 0.8, 0.0])
    touching = added_mass_matrix(np.array([[0, 0, 0], 3.0 * e]), [R1, R2], rho, "lamb")
    inside = added_mass_matrix(np.array([[0, 0, 0], 2.5 * e]), [R1, R2], rho, "lamb")
    np.testing.assert_allclose(inside, touching, rtol=1e-14, atol=1e-14)


# ------------------------------------------------------------ 2, 3. conservation laws
def _relative_drift(values: np.ndarray, scale: float) -> float:
    return float(np.abs(values - values[0]).max() / scale)


@pytest.mark.parametrize(
    "kw",
    [{}, {"gravity": (0.0, -9.81, 0.0), "k_y": 30.0, "variant": "lamb", "obstacle": (0.0, 3.5)}],
    ids=["plain", "gravity-lamb-obstacle"],
)
def test_energy_of_a_pendulum_beside_a_free_sphere_is_conserved(kw) -> None:
    mech = Mechanism.from_model(examples.pendulum_and_sphere(**kw))
    assert mech.free_names == ("swing", "bx", "by")
    run = simulate(mech, [0.6, 4.2, 3.4], [-0.2, 0.0, 0.0], np.linspace(0.0, 6.0, 121))
    n = run.centres.shape[1]
    for i, j in itertools.combinations(range(n), 2):  # never touching: smooth coefficients
        assert np.linalg.norm(run.centres[:, j] - run.centres[:, i], axis=-1).min() > 2.0
    assert np.ptp(run.joint("bx")) > 1e-2  # the pendulum's flow does push the ball
    E = energy(mech, run.q, run.qdot)
    kinetic = E - energy(mech, run.q, np.zeros_like(run.qdot))
    drift = _relative_drift(E, kinetic.max())
    print(f"pendulum {kw}: energy drift {drift:.3g} of the largest kinetic energy")
    assert drift <= 1e-9


def test_a_floating_body_conserves_momentum_angular_momentum_and_energy() -> None:
    mech = Mechanism.from_model(examples.planar_floater())
    rng = np.random.default_rng(3)
    qdot0 = rng.normal(scale=0.4, size=len(mech.free))
    run = simulate(mech, np.zeros(len(mech.free)), qdot0, np.linspace(0.0, 4.0, 41))
    p, L = momentum(mech, run.q, run.qdot), angular_momentum(mech, run.q, run.qdot)
    E = energy(mech, run.q, run.qdot)
    scale = np.abs(p[0]).max()
    assert scale > 0.1 and abs(L[0, 2]) > 0.1 and np.ptp(run.joint("th")) > 0.1
    drifts = _relative_drift(p, scale), _relative_drift(L, abs(L[0, 2]))
    print(f"floater drifts: p {drifts[0]:.3g}, L {drifts[1]:.3g}")
    assert _relative_drift(p, scale) <= 1e-9
    assert _relative_drift(L, abs(L[0, 2])) <= 1e-9
    assert _relative_drift(E, E[0]) <= 1e-9


def test_the_free_swimmer_conserves_linear_momentum() -> None:
    model, stroke = examples.three_sphere_swimmer()
    mech = Mechanism.from_model(model, prescribed=stroke)
    run = simulate(mech, [0.0], [0.3], np.linspace(0.0, 2 * math.pi, 31))
    px = momentum(mech, run.q, run.qdot)[:, 0]
    scale = 3 * 1.0 * 0.3  # the shells' momentum at the start alone
    assert abs(px[0]) > scale
    print(f"swimmer momentum drift {_relative_drift(px, scale):.3g}")
    assert _relative_drift(px, scale) <= 1e-9


# ------------------------------------------------------------ 4. the isolated sphere
@pytest.mark.parametrize("L", [3.0, 0.0], ids=["pendulum", "spinning-in-place"])
def test_a_far_sphere_on_a_hinge_adds_mass_at_its_centre_and_no_rotational_inertia(L) -> None:
    m, R, k, rho = 1.5, 1.0, 4.0, 1.0
    mech = Mechanism.from_model(examples.hinge_bob(rho=rho, R=R, shell=m, L=L, k=k))
    added = 2 / 3 * math.pi * rho * R**3
    inertia = (m + added) * L**2 + 2 / 3 * m * R**2  # thin shell about its own centre
    omega = math.sqrt(k / inertia)
    t = np.linspace(0.0, 2 * math.pi / omega, 21)
    run = simulate(mech, [0.4], [0.0], t)
    np.testing.assert_allclose(run.joint("swing"), 0.4 * np.cos(omega * t), rtol=0, atol=1e-9)


def test_a_far_gravity_pendulum_has_the_small_oscillation_period() -> None:
    m, R, L, k, g = 1.5, 1.0, 3.0, 1.0, 9.81
    mech = Mechanism.from_model(examples.hinge_bob(shell=m, R=R, L=L, k=k, gravity=(g, 0, 0)))
    inertia = (m + 2 / 3 * math.pi * R**3) * L**2 + 2 / 3 * m * R**2
    omega = math.sqrt((k + m * g * L) / inertia)  # the added mass has inertia, not weight
    t = np.linspace(0.0, 2 * math.pi / omega, 21)
    run = simulate(mech, [1e-3], [0.0], t)
    np.testing.assert_allclose(run.joint("swing"), 1e-3 * np.cos(omega * t), rtol=0, atol=1e-8)


def test_gravity_compensation_scales_the_weight_in_the_reference_and_in_mujoco() -> None:
    """body_gravcomp c leaves (1 - c) m g acting: the far pendulum's small-oscillation rate
    becomes sqrt((k + (1 - c) m g L) / I), in the reference and in MuJoCo's run."""
    m, R, L, k, g, c = 1.5, 1.0, 3.0, 1.0, 9.81, 0.4
    model = examples.hinge_bob(shell=m, R=R, L=L, k=k, gravity=(g, 0, 0), gravcomp=c)
    inertia = (m + 2 / 3 * math.pi * R**3) * L**2 + 2 / 3 * m * R**2
    omega = math.sqrt((k + (1 - c) * m * g * L) / inertia)
    t = np.linspace(0.0, 2 * math.pi / omega, 21)
    run = simulate(Mechanism.from_model(model), [1e-3], [0.0], t)
    np.testing.assert_allclose(run.joint("swing"), 1e-3 * np.cos(omega * t), rtol=0, atol=1e-8)
    model.opt.integrator, model.opt.timestep = mujoco.mjtIntegrator.mjINT_RK4, 1e-3
    data = mujoco.MjData(model)
    data.qpos[model.joint("swing").qposadr[0]] = 1e-3
    steps = round(t[-1] / model.opt.timestep)
    mujoco.mj_step(model, data, steps)
    swing = data.qpos[model.joint("swing").qposadr[0]]
    assert abs(swing - 1e-3 * math.cos(omega * steps * model.opt.timestep)) < 1e-8


def test_a_sphere_on_a_uniformly_turning_rod_flies_out_as_cosh() -> None:
    """Rheonomic hinge: in the rotating frame the bead's radial equation is (m + m_a) r'' =
    (m + m_a) omega^2 r (centrifugal; Coriolis is taken by the rod), so r = r0 cosh(omega t)."""
    omega, r0 = 0.8, 0.5
    model, turn = examples.rotating_rod(omega=omega, r0=r0)
    mech = Mechanism.from_model(model, prescribed=turn)
    assert mech.free_names == ("r",)
    t = np.linspace(0.0, 3.0, 16)
    run = simulate(mech, [0.0], [0.0], t)
    radius = np.linalg.norm(run.centres[:, 0, :2], axis=-1)
    np.testing.assert_allclose(radius, r0 * np.cosh(omega * t), rtol=1e-9)


# ------------------------------------------------------------ 5. the swimmer's geometric phase
def test_zero_impulse_displacement_of_the_three_sphere_stroke() -> None:
    model, stroke = examples.three_sphere_swimmer()
    mech = Mechanism.from_model(model, prescribed=stroke)
    dx = zero_impulse_displacement(mech)
    rev_model, rev_stroke = examples.three_sphere_swimmer(reverse=True)
    dx_rev = zero_impulse_displacement(Mechanism.from_model(rev_model, prescribed=rev_stroke))
    print(f"zero-impulse displacement per cycle: {dx!r} (reversed stroke {dx_rev!r})")
    assert abs(dx) > 1e-3  # a net displacement, well above the integration tolerance
    assert dx_rev == pytest.approx(-dx, rel=1e-9)  # the loop traversed backwards
    # the dynamics from zero momentum: momentum stays zero, so each cycle moves by dx
    period = 2 * math.pi
    run = simulate(mech, [0.0], [zero_momentum_rate(mech, 0.0, 0.0)], [0.0, period, 2 * period])
    per_cycle = run.joint("x")[2] - run.joint("x")[1]
    print(f"simulated displacement in the second cycle: {per_cycle!r}")
    assert per_cycle == pytest.approx(dx, rel=1e-8)


# ------------------------------------------------------------ errors
def test_errors_name_the_joint_and_the_bodies() -> None:
    spec = mujoco.MjSpec()
    declare_fluid(spec, 1.0)
    for name, x in (("left", 0.0), ("right", 1.5)):
        body = spec.worldbody.add_body(name=name, pos=[x, 0, 0])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.0, 0, 0])
        body.add_joint(name=f"{name}_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        tag_fluid_sphere(body)
    with pytest.raises(ValueError, match="'left' and 'right' overlap"):
        Mechanism.from_model(spec.compile())
    spec.body("right").pos = [3.0, 0, 0]
    spec.body("right").add_joint(name="wobble", type=mujoco.mjtJoint.mjJNT_BALL)
    with pytest.raises(NotImplementedError, match="joint 'wobble' is a ball joint"):
        Mechanism.from_model(spec.compile())
