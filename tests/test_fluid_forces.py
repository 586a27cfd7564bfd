"""The fluid forces as physics: Lamb's energy (Eqs. 3, 9, 12), Euler-Lagrange consistency,
frame covariance, pairwise superposition, far-field and contact limits."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hydro_plugin
from hydro_plugin.forces import added_inertia, generalized_terms, velocity_terms
from mjcf import builder

RHO, R1, R2 = 1.3, 2.0, 1.5


def fluid(variant: str = "paper", n: int = 2, radii: tuple[float, ...] = (R1, R2, 1.0)):
    """A planar fluid model of n spheres (the paper's planar model, plus a third sphere)."""
    config = builder.planar(
        rho=RHO, R=radii[:2], positions=((-4.0, 0.0), (4.0, 1.0)), variant=variant
    )
    spec = builder.build_spec(config)
    if n == 3:
        builder.add_fluid_sphere(spec, "sphere3", R=radii[2], position=(0.0, 7.0), m=5.0)
    return hydro_plugin.read_fluid_model(spec.compile())


def lamb_pair_energy(p1, p2, v1, v2, variant="paper", rho=RHO, Ra=R1, Rb=R2):
    """Eq. 12: T_x + T_y in the frame of the line of centres, minus the isolated added masses."""
    r = np.asarray(p2) - np.asarray(p1)
    d = np.linalg.norm(r)
    e = r / d
    k = 3.0 * Ra**3 * Rb**3 / d**6
    kt = k if variant == "paper" else 0.25 * k
    added = [2 / 3 * math.pi * rho * Ra**3, 2 / 3 * math.pi * rho * Rb**3]
    Nx = 2 * math.pi * rho * Ra**3 * Rb**3 / d**3
    Ny = Nx / 2
    a1, a2 = e @ v1, e @ v2  # along the line of centres (Eq. 11)
    b1, b2 = np.asarray(v1) - a1 * e, np.asarray(v2) - a2 * e  # across it
    Tx = 0.5 * added[0] * k * a1**2 - Nx * a1 * a2 + 0.5 * added[1] * k * a2**2  # Eq. 3
    Ty = 0.5 * added[0] * kt * b1 @ b1 + Ny * b1 @ b2 + 0.5 * added[1] * kt * b2 @ b2  # Eq. 9
    return Tx + Ty


@pytest.mark.parametrize("variant", ["paper", "lamb"])
def test_kinetic_energy_is_lambs(variant: str) -> None:
    f = fluid(variant)
    rng = np.random.default_rng(1)
    for _ in range(20):
        P = np.zeros((2, 3))
        P[:, :2] = rng.uniform(-6, 6, (2, 2))
        if np.linalg.norm(P[1] - P[0]) < 4:
            continue
        V = np.zeros((2, 3))
        V[:, :2] = rng.normal(size=(2, 2))
        T = 0.5 * V.ravel() @ added_inertia(f, P) @ V.ravel()
        assert T == pytest.approx(lamb_pair_energy(P[0], P[1], V[0], V[1], variant), rel=1e-12)


def test_lamb_variant_changes_only_the_transverse_self_term() -> None:
    P = np.array([[0.0, 0, 0], [6.0, 0, 0]])
    paper, lamb = added_inertia(fluid("paper"), P), added_inertia(fluid("lamb"), P)
    diff = lamb - paper
    along = [0, 3]  # x components of the two spheres: along the line of centres
    np.testing.assert_allclose(diff[np.ix_(along, along)], 0, atol=1e-15)
    np.testing.assert_allclose(diff[0, 3], 0, atol=1e-15)  # coupling unchanged
    # transverse self term: (3/4 - 3) (2/3) pi rho R1^3 R1^3 R2^3 / d^6
    expected = (0.75 - 3.0) * 2 / 3 * math.pi * RHO * R1**3 * R1**3 * R2**3 / 6.0**6
    assert diff[1, 1] == pytest.approx(expected, rel=1e-12)


def numerical_lagrange_force(f, P, V, Vdot, eps=1e-6):
    """-(d/dt dT/dV) + dT/dP by central differences of T = 1/2 V.A(P)V (nothing else)."""

    def T(Q):
        return 0.5 * V.ravel() @ added_inertia(f, Q) @ V.ravel()

    dT_dP = np.zeros(P.size)
    for k in range(P.size):
        dP = np.zeros(P.size)
        dP[k] = eps
        dT_dP[k] = (T(P + dP.reshape(P.shape)) - T(P - dP.reshape(P.shape))) / (2 * eps)
    A_dot = (added_inertia(f, P + eps * V) - added_inertia(f, P - eps * V)) / (2 * eps)
    return -(added_inertia(f, P) @ Vdot.ravel() + A_dot @ V.ravel()) + dT_dP


@pytest.mark.parametrize("variant", ["paper", "lamb"])
@pytest.mark.parametrize("n", [2, 3])
def test_force_is_the_euler_lagrange_force_of_the_energy(variant: str, n: int) -> None:
    f = fluid(variant, n)
    rng = np.random.default_rng(7)
    for _ in range(10):
        P = np.array([[-4.0, 0.3, 0.2], [4.0, 1.0, -0.5], [0.5, 7.0, 1.0]])[:n] + rng.normal(
            0, 0.5, (n, 3)
        )
        V, Vdot = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        force = -added_inertia(f, P) @ Vdot.ravel() + velocity_terms(f, P, V).ravel()
        np.testing.assert_allclose(
            force, numerical_lagrange_force(f, P, V, Vdot), rtol=1e-6, atol=1e-9
        )


def random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_forces_turn_with_the_configuration() -> None:
    """Eq. 12 is written in the frame of the line of centres: rotating everything rotates g."""
    f = fluid("lamb", 3)
    rng = np.random.default_rng(3)
    P = np.array([[-4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 7.0, 0.0]])
    V = rng.normal(size=(3, 3))
    Q = random_rotation(rng)
    g = velocity_terms(f, P, V)
    np.testing.assert_allclose(velocity_terms(f, P @ Q.T, V @ Q.T), g @ Q.T, atol=1e-12)
    A = added_inertia(f, P)
    big_Q = np.kron(np.eye(3), Q)
    np.testing.assert_allclose(added_inertia(f, P @ Q.T), big_Q @ A @ big_Q.T, atol=1e-12)


def test_translation_invariance_means_no_net_configuration_force() -> None:
    """sum_i dT/dp_i = 0: what conserves the total momentum (checked in the rollouts too)."""
    f = fluid("paper", 3)
    rng = np.random.default_rng(5)
    P = np.array([[-4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 7.0, 0.0]])
    V = rng.normal(size=(3, 3))
    shift = np.zeros_like(P)
    shift[:, 0] = 0.37
    np.testing.assert_allclose(added_inertia(f, P + shift), added_inertia(f, P), atol=1e-15)
    # total rate of change of impulse equals the sum of forces: sum_i (g_i + (dA/dt V)_i) = 0
    eps = 1e-6
    A_dot = (added_inertia(f, P + eps * V) - added_inertia(f, P - eps * V)) / (2 * eps)
    net = (velocity_terms(f, P, V).ravel() + A_dot @ V.ravel()).reshape(3, 3).sum(axis=0)
    np.testing.assert_allclose(net, 0.0, atol=1e-7)


def test_three_spheres_superpose_pairwise() -> None:
    f3 = fluid("paper", 3)
    P = np.array([[-4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 7.0, 0.0]])
    V = np.random.default_rng(2).normal(size=(3, 3))
    E = 0.5 * V.ravel() @ added_inertia(f3, P) @ V.ravel()
    radii = (R1, R2, 1.0)
    pairs = [(0, 1), (0, 2), (1, 2)]
    expected = sum(
        lamb_pair_energy(P[i], P[j], V[i], V[j], Ra=radii[i], Rb=radii[j]) for i, j in pairs
    )
    assert E == pytest.approx(expected, rel=1e-12)


def test_far_field_decay() -> None:
    """Coupling falls as d^-3 (N_x), self terms as d^-6; forces vanish far apart."""
    f = fluid()
    V = np.array([[1.0, 0.5, 0.0], [-0.3, 0.8, 0.0]])
    norms = []
    for d in (50.0, 100.0):
        P = np.array([[0.0, 0, 0], [d, 0, 0]])
        A = added_inertia(f, P)
        assert A[0, 3] == pytest.approx(-2 * math.pi * RHO * R1**3 * R2**3 / d**3, rel=1e-12)
        assert A[1, 4] == pytest.approx(math.pi * RHO * R1**3 * R2**3 / d**3, rel=1e-12)
        norms.append(np.linalg.norm(velocity_terms(f, P, V)))
    assert norms[0] / norms[1] == pytest.approx(16.0, rel=0.01)  # d^-4, as Eq. 4


def test_forces_stay_finite_at_and_inside_contact() -> None:
    f = fluid()
    V = np.array([[1.0, 0.5, 0.0], [-1.0, 0.2, 0.0]])
    contact = R1 + R2
    values = []
    for d in (contact * 1.0000001, contact, 0.97 * contact, 0.5 * contact):
        P = np.array([[0.0, 0, 0], [d, 0.0, 0]])
        A, g = added_inertia(f, P), velocity_terms(f, P, V)
        assert np.all(np.isfinite(A)) and np.all(np.isfinite(g))
        values.append(A)
    np.testing.assert_allclose(values[0], values[1], rtol=1e-6)  # continuous at contact
    np.testing.assert_allclose(values[2], values[1], rtol=1e-12)  # held at the contact value


def test_generalized_terms_map_through_the_joints() -> None:
    """For the planar model the joints are the centre coordinates: A_q and G_q are A and g."""
    model = builder.build_model(builder.planar(rho=RHO, R=(R1, R2)))
    f = hydro_plugin.read_fluid_model(model)
    data = mujoco.MjData(model)
    data.qvel[:] = np.random.default_rng(0).normal(size=model.nv)
    mujoco.mj_kinematics(model, data)
    A_q, G_q = generalized_terms(f, data.xpos[f.body_ids], data.qvel)
    P = data.xpos[f.body_ids]
    V = np.zeros((2, 3))
    V[0, :2] = data.qvel[[0, 1]]
    V[1, :2] = data.qvel[[3, 4]]
    sphere_dofs = [0, 1, 3, 4]
    np.testing.assert_allclose(
        A_q[np.ix_(sphere_dofs, sphere_dofs)],
        added_inertia(f, P)[np.ix_([0, 1, 3, 4], [0, 1, 3, 4])],
        atol=1e-15,
    )
    np.testing.assert_allclose(
        G_q[sphere_dofs], velocity_terms(f, P, V).ravel()[[0, 1, 3, 4]], atol=1e-14
    )
    np.testing.assert_allclose(A_q[:, [2, 5]], 0.0)  # internal masses do not move the fluid
