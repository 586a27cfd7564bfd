"""The physics kernel against independent closed forms (paper Eqs. 3, 4, 9, 10, 11, 12).

Everything here calls :mod:`hydro_plugin.kernel` directly, with no MuJoCo model, so the same file
also runs with ``NUMBA_DISABLE_JIT=1`` (tests/test_jit_disabled.py): the compiled plugin and the
Python API run this one source. Keep it fast in both modes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydro_plugin import kernel

RHO, R1, R2, R3 = 1.3, 2.0, 1.5, 1.0
RADII = np.array([R1, R2, R3])
VARIANT = {"paper": kernel.PAPER, "lamb": kernel.LAMB}


def terms(P, V, variant="paper", radii=RADII, rho=RHO):
    """(A, g) of the kernel for centres P and velocities V, both (n, 3)."""
    P, V = np.asarray(P, float), np.asarray(V, float)
    n = P.shape[0]
    A, g = np.zeros((3 * n, 3 * n)), np.zeros(3 * n)
    status = kernel.pair_terms(
        rho, VARIANT[variant], radii[:n].copy(), P.ravel(), V.ravel(), A, g, np.zeros(0)
    )
    assert status == -1
    return A, g


def energy(P, V, variant="paper", radii=RADII):
    """The fluid's kinetic energy beyond the isolated added masses (see test_isolated_*)."""
    A, _ = terms(P, V, variant, radii)
    n = np.asarray(P).shape[0]
    A -= np.diag(np.repeat([kernel.added_mass(RHO, R) for R in radii[:n]], 3))
    V = np.asarray(V, float).ravel()
    return 0.5 * V @ A @ V


def test_isolated_added_masses_are_the_far_field_inertia() -> None:
    """Far apart, A is diag((2/3) pi rho R_i^3) on each sphere's three translations."""
    P = np.array([[0.0, 0, 0], [1e5, 0, 0], [0, 1e5, 0]])
    A, _ = terms(P, np.zeros((3, 3)))
    iso = [2 / 3 * math.pi * RHO * R**3 for R in RADII]
    np.testing.assert_allclose(A, np.diag(np.repeat(iso, 3)), rtol=0, atol=1e-12)


def lamb_pair_energy(p1, p2, v1, v2, variant="paper", rho=RHO, Ra=R1, Rb=R2):
    """Eq. 12, T_x + T_y in the frame of the line of centres, less the isolated added masses."""
    r = np.asarray(p2, float) - np.asarray(p1, float)
    d = np.linalg.norm(r)
    e = r / d
    k = 3.0 * Ra**3 * Rb**3 / d**6
    kt = k if variant == "paper" else 0.25 * k  # Lamb's 3/4 in place of 3 across the line
    added = [2 / 3 * math.pi * rho * Ra**3, 2 / 3 * math.pi * rho * Rb**3]
    Nx = 2 * math.pi * rho * Ra**3 * Rb**3 / d**3
    Ny = Nx / 2
    a1, a2 = e @ v1, e @ v2  # along the line of centres (Eq. 11)
    b1, b2 = np.asarray(v1) - a1 * e, np.asarray(v2) - a2 * e  # across it
    Tx = 0.5 * added[0] * k * a1**2 - Nx * a1 * a2 + 0.5 * added[1] * k * a2**2  # Eq. 3
    Ty = 0.5 * added[0] * kt * b1 @ b1 + Ny * b1 @ b2 + 0.5 * added[1] * kt * b2 @ b2  # Eq. 9
    return Tx + Ty


# ------------------------------------------------------------------ coefficients
@pytest.mark.parametrize("d", [4.0, 7.5, 30.0])
def test_coefficients_are_the_papers(d: float) -> None:
    assert kernel.N_x(RHO, R1, R2, d) == pytest.approx(
        2 * math.pi * RHO * R1**3 * R2**3 / d**3, rel=1e-14
    )  # Eq. 3
    assert kernel.N_y(RHO, R1, R2, d) == pytest.approx(0.5 * kernel.N_x(RHO, R1, R2, d))  # Eq. 9
    assert kernel.added_mass(RHO, R1) == pytest.approx(2 / 3 * math.pi * RHO * R1**3, rel=1e-15)
    # Eq. 3: M_1 = m_1 + (2/3) pi rho R_1^3 (1 + 3 R_1^3 R_2^3 / d^6)
    M1 = 0.7 + 2 / 3 * math.pi * RHO * R1**3 * (1 + 3 * R1**3 * R2**3 / d**6)
    assert kernel.effective_mass(RHO, R1, R1, R2, d, 0.7) == pytest.approx(M1, rel=1e-14)


def test_effective_mass_tends_to_the_isolated_added_mass() -> None:
    far = kernel.effective_mass(RHO, R2, R1, R2, 1e4, 0.0)
    assert far == pytest.approx(kernel.added_mass(RHO, R2), rel=1e-20)


@pytest.mark.parametrize("d", [5.0, 9.0])
def test_mean_forces_are_minus_the_distance_derivative_of_the_coupling(d: float) -> None:
    """Eq. 4: F_x = -dN_x/dd [x1' x2'] = 6 pi rho R1^3 R2^3 / d^4 [x1' x2']; Eq. 10 is half."""
    h = 1e-5 * d
    dN = (kernel.N_x(RHO, R1, R2, d + h) - kernel.N_x(RHO, R1, R2, d - h)) / (2 * h)
    assert kernel.mean_force_x(RHO, R1, R2, d, 0.3) == pytest.approx(-dN * 0.3, rel=1e-8)
    assert kernel.mean_force_x(RHO, R1, R2, d, 1.0) == pytest.approx(
        6 * math.pi * RHO * R1**3 * R2**3 / d**4, rel=1e-14
    )
    assert kernel.mean_force_y(RHO, R1, R2, d, 0.3) == pytest.approx(
        0.5 * kernel.mean_force_x(RHO, R1, R2, d, 0.3), rel=1e-14
    )


# ------------------------------------------------------------------ energy
@pytest.mark.parametrize("variant", ["paper", "lamb"])
def test_energy_on_a_line_is_eq_3(variant: str) -> None:
    """Spheres on x: T = 1/2 (M1 - m1 - a1) x1'^2 + 1/2 (M2 - m2 - a2) x2'^2 - N_x x1' x2'."""
    for d, v1, v2 in [(5.0, 0.4, -1.1), (8.0, 1.0, 1.0), (12.0, -0.3, 0.2)]:
        P, V = [[-1.0, 0, 0], [d - 1.0, 0, 0]], [[v1, 0, 0], [v2, 0, 0]]
        # M_i - m_i - (2/3) pi rho R_i^3 = (2/3) pi rho R_i^3 * 3 R1^3 R2^3 / d^6
        M1, M2 = (2 * math.pi * RHO * R**3 * R1**3 * R2**3 / d**6 for R in (R1, R2))
        Nx = 2 * math.pi * RHO * R1**3 * R2**3 / d**3
        expected = 0.5 * M1 * v1**2 + 0.5 * M2 * v2**2 - Nx * v1 * v2
        assert energy(P, V, variant) == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize("variant", ["paper", "lamb"])
def test_energy_in_the_plane_and_in_space_is_eq_12(variant: str) -> None:
    rng = np.random.default_rng(1)
    checked = 0
    while checked < 20:
        P = rng.uniform(-6, 6, (2, 3))
        if checked < 10:
            P[:, 2] = 0.0  # the paper's plane first, then general positions
        if np.linalg.norm(P[1] - P[0]) < R1 + R2 + 0.1:
            continue
        V = rng.normal(size=(2, 3))
        if checked < 10:
            V[:, 2] = 0.0
        expected = lamb_pair_energy(P[0], P[1], V[0], V[1], variant)
        assert energy(P, V, variant, RADII[:2]) == pytest.approx(expected, rel=1e-12)
        checked += 1


def test_lamb_variant_changes_only_the_transverse_self_term() -> None:
    P, V = [[0.0, 0, 0], [6.0, 0, 0]], np.zeros((2, 3))
    diff = terms(P, V, "lamb")[0] - terms(P, V, "paper")[0]
    along = [0, 3]  # x components: along the line of centres
    np.testing.assert_allclose(diff[np.ix_(along, along)], 0, atol=1e-15)
    np.testing.assert_allclose(diff[:3, 3:], 0, atol=1e-15)  # coupling unchanged
    # (3/4 - 3) (2/3) pi rho R_i^3 R1^3 R2^3 / d^6 across the line, for each sphere
    for block, R in ((1, R1), (4, R2)):
        expected = (0.75 - 3.0) * 2 / 3 * math.pi * RHO * R**3 * R1**3 * R2**3 / 6.0**6
        assert diff[block, block] == pytest.approx(expected, rel=1e-12)


def test_energy_is_positive_definite_in_the_bodies_it_adds_to() -> None:
    """With the isolated added masses the fluid's whole kinetic energy is positive."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        P = np.array([[0.0, 0, 0], [R1 + R2 + rng.uniform(0, 3), 0, 0], [0, 6.0, 0]])
        A, _ = terms(P, np.zeros((3, 3)))
        assert np.linalg.eigvalsh(A).min() > 0


def test_three_spheres_superpose_pairwise() -> None:
    P = np.array([[-4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 7.0, 0.5]])
    V = np.random.default_rng(2).normal(size=(3, 3))
    expected = sum(
        lamb_pair_energy(P[i], P[j], V[i], V[j], Ra=RADII[i], Rb=RADII[j])
        for i, j in [(0, 1), (0, 2), (1, 2)]
    )
    assert energy(P, V) == pytest.approx(expected, rel=1e-12)


# ------------------------------------------------------------------ forces
def lagrange_force(P, V, Vdot, variant, eps=1e-6):
    """-(d/dt dT/dV) + dT/dP by central differences of T = 1/2 V.A(P) V alone."""
    n = P.shape[0]

    def A_at(Q):
        return terms(Q, V, variant, RADII[:n])[0]

    dT = np.zeros(P.size)
    for k in range(P.size):
        dP = np.zeros(P.size)
        dP[k] = eps
        dP = dP.reshape(P.shape)
        dT[k] = energy(P + dP, V, variant, RADII[:n]) - energy(P - dP, V, variant, RADII[:n])
        dT[k] /= 2 * eps
    A_dot = (A_at(P + eps * V) - A_at(P - eps * V)) / (2 * eps)
    return -(A_at(P) @ Vdot.ravel() + A_dot @ V.ravel()) + dT


@pytest.mark.parametrize("variant", ["paper", "lamb"])
@pytest.mark.parametrize("n", [2, 3])
def test_force_is_the_euler_lagrange_force_of_the_energy(variant: str, n: int) -> None:
    rng = np.random.default_rng(7)
    for _ in range(4):
        P = np.array([[-4.0, 0.3, 0.2], [4.0, 1.0, -0.5], [0.5, 7.0, 1.0]])[:n]
        P = P + rng.normal(0, 0.5, (n, 3))
        V, Vdot = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        A, g = terms(P, V, variant, RADII[:n])
        force = -A @ Vdot.ravel() + g
        np.testing.assert_allclose(force, lagrange_force(P, V, Vdot, variant), rtol=1e-6, atol=1e-9)


def test_forces_turn_with_the_configuration() -> None:
    """Eq. 12 lives in the frame of the line of centres: rotating everything rotates A and g."""
    rng = np.random.default_rng(3)
    P = np.array([[-4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 7.0, 0.0]])
    V = rng.normal(size=(3, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = q * np.sign(np.linalg.det(q))
    A, g = terms(P, V, "lamb")
    A_rot, g_rot = terms(P @ Q.T, V @ Q.T, "lamb")
    np.testing.assert_allclose(g_rot.reshape(3, 3), g.reshape(3, 3) @ Q.T, atol=1e-12)
    big = np.kron(np.eye(3), Q)
    np.testing.assert_allclose(A_rot, big @ A @ big.T, atol=1e-12)


def test_the_fluid_exerts_no_net_force_on_the_system() -> None:
    """Translation invariance: A(P + c) = A(P), and the fluid impulse changes only through the
    spheres, sum_i (g + (dA/dt) V)_i = 0: what conserves the total momentum."""
    rng = np.random.default_rng(5)
    P = np.array([[-4.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 7.0, 0.0]])
    V = rng.normal(size=(3, 3))
    A, g = terms(P, V)
    np.testing.assert_allclose(terms(P + [0.37, -1.2, 0.4], V)[0], A, atol=1e-15)
    eps = 1e-6
    A_dot = (terms(P + eps * V, V)[0] - terms(P - eps * V, V)[0]) / (2 * eps)
    net = (g + A_dot @ V.ravel()).reshape(3, 3).sum(axis=0)
    np.testing.assert_allclose(net, 0.0, atol=1e-7)


def test_far_field_decay() -> None:
    """Couplings fall as d^-3 (N_x along, N_y across), self terms as d^-6, forces as d^-4."""
    V = np.array([[1.0, 0.5, 0.0], [-0.3, 0.8, 0.0]])
    norms = []
    for d in (50.0, 100.0):
        A, g = terms([[0.0, 0, 0], [d, 0, 0]], V, radii=RADII[:2])
        assert A[0, 3] == pytest.approx(-2 * math.pi * RHO * R1**3 * R2**3 / d**3, rel=1e-12)
        assert A[1, 4] == pytest.approx(math.pi * RHO * R1**3 * R2**3 / d**3, rel=1e-12)
        norms.append(np.linalg.norm(g))
    assert norms[0] / norms[1] == pytest.approx(16.0, rel=0.01)


def test_coefficients_are_held_at_their_contact_value() -> None:
    """The series is evaluated at max(d, R1 + R2): finite, continuous at contact, constant inside
    (so on a line, where the direction cannot turn, the velocity force vanishes inside)."""
    V = np.array([[1.0, 0.5, 0.0], [-1.0, 0.2, 0.0]])
    contact = R1 + R2
    A = {}
    for d in (contact * (1 + 1e-9), contact, 0.97 * contact, 0.5 * contact):
        A[d], g = terms([[0.0, 0, 0], [d, 0, 0]], V, radii=RADII[:2])
        assert np.all(np.isfinite(A[d])) and np.all(np.isfinite(g))
    np.testing.assert_allclose(A[contact * (1 + 1e-9)], A[contact], rtol=1e-8)
    np.testing.assert_allclose(A[0.97 * contact], A[contact], rtol=1e-14)
    np.testing.assert_allclose(A[0.5 * contact], A[contact], rtol=1e-14)
    on_line = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    _, g = terms([[0.0, 0, 0], [0.9 * contact, 0, 0]], on_line, radii=RADII[:2])
    np.testing.assert_array_equal(g, 0.0)
    _, g = terms([[0.0, 0, 0], [1.1 * contact, 0, 0]], on_line, radii=RADII[:2])
    assert np.abs(g).max() > 1e-3  # outside contact the same motion is pushed


def test_coincident_centres_are_reported_by_pair() -> None:
    P = np.array([[0.0, 0, 0], [5.0, 0, 0], [5.0, 0, 0]]).ravel()
    A, g = np.zeros((9, 9)), np.zeros(9)
    # pairs in order (0, 1), (0, 2), (1, 2): the third one coincides
    no_table = np.zeros(0)
    assert kernel.pair_terms(RHO, kernel.PAPER, RADII.copy(), P, np.zeros(9), A, g, no_table) == 2


# ------------------------------------------------------------------ linear algebra
def test_generalized_terms_are_the_jacobian_transforms() -> None:
    rng = np.random.default_rng(11)
    J = rng.normal(size=(6, 5))
    J[:, [1, 3]] = 0.0  # dofs that move no sphere
    B = rng.normal(size=(6, 6))
    A, g = B + B.T, rng.normal(size=6)
    A_q, G_q = np.full((5, 5), np.nan), np.full(5, np.nan)
    kernel.generalized(J, A, g, A_q, G_q)
    np.testing.assert_allclose(A_q, J.T @ A @ J, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(G_q, J.T @ g, rtol=1e-13, atol=1e-13)


def random_spd(rng, n):
    B = rng.normal(size=(n, n))
    return B @ B.T + n * np.eye(n)


@pytest.mark.parametrize("n", [1, 4, 9])
def test_cholesky_solve_matches_numpy(n: int) -> None:
    rng = np.random.default_rng(n)
    H, x = random_spd(rng, n), rng.normal(size=n)
    y = x.copy()
    assert kernel.cholesky_solve(H.copy(), y)
    np.testing.assert_allclose(y, np.linalg.solve(H, x), rtol=1e-12)


def test_cholesky_solve_refuses_an_indefinite_matrix() -> None:
    H = np.diag([2.0, -1.0, 3.0])
    assert not kernel.cholesky_solve(H, np.ones(3))
    assert not kernel.cholesky_solve(np.zeros((2, 2)), np.ones(2))


def test_coupled_solve_gives_the_acceleration_mujoco_reproduces() -> None:
    """(M + A_q) q'' = f + G_q, and with tau = G_q - A_q q'' MuJoCo's M q'' = f + tau agrees."""
    rng = np.random.default_rng(2)
    nv = 6
    M = random_spd(rng, nv)
    B = rng.normal(size=(nv, 3))
    A_q = B @ B.T  # fluid inertia: positive semi-definite, rank 3
    f, G_q = rng.normal(size=nv), rng.normal(size=nv)
    qacc, tau, piv = np.zeros(nv), np.zeros(nv), np.zeros(nv)
    assert kernel.coupled_solve(M.copy(), A_q, f, G_q, qacc, tau, True, piv)
    np.testing.assert_allclose(qacc, np.linalg.solve(M + A_q, f + G_q), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.solve(M, f + tau), qacc, rtol=1e-10)
    assert not kernel.coupled_solve(-M, A_q, f, G_q, qacc, tau, True, piv)
    # an implicit integrator's W = M - h D need not be symmetric: LU
    W = M + 0.3 * rng.normal(size=(nv, nv))
    assert kernel.coupled_solve(W.copy(), A_q, f, G_q, qacc, tau, False, piv)
    np.testing.assert_allclose(qacc, np.linalg.solve(W + A_q, f + G_q), rtol=1e-10)
    np.testing.assert_allclose(np.linalg.solve(W, f + tau), qacc, rtol=1e-9)
    assert not kernel.coupled_solve(np.zeros((nv, nv)), np.zeros((nv, nv)), f, G_q, qacc, tau,
                                    False, piv)  # fmt: skip


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_small_solve_matches_numpy_and_pivots(n: int) -> None:
    rng = np.random.default_rng(10 + n)
    H, x = rng.normal(size=(n, n)), rng.normal(size=n)
    if n > 1:
        H[0, 0] = 0.0  # a zero leading pivot: elimination must swap rows
    y = x.copy()
    assert kernel.small_solve(H.copy(), y)
    np.testing.assert_allclose(y, np.linalg.solve(H, x), rtol=1e-10, atol=1e-12)


def test_small_solve_refuses_a_singular_matrix() -> None:
    for n in (2, 3):
        H = np.ones((n, n))
        assert not kernel.small_solve(H, np.ones(n))
