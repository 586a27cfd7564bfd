"""The compiled many-body kernel (hydro_plugin.kernel.manybody) against the independent numpy
solvers of hydro_plugin.exact, against finite differences of its own energy, and under the
symmetries of the ideal-flow problem (issue 11: N >= 3 spheres, forces consistent with T)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import plain_python_errors

from hydro_plugin.exact import coaxial, multipole
from hydro_plugin.kernel import manybody, near_field

NO_REDUCTION = (manybody.SOLVE_TOL, manybody.NO_REDUCTION)  # manybody_terms' last arguments

RHO = 1.3
S = 2.5  # spacing in radii (issue 11)
TRIPLES = {
    "collinear": [[0.0, 0, 0], [S, 0, 0], [2 * S, 0, 0]],
    "triangle": [[0.0, 0, 0], [S, 0, 0], [S / 2, S * math.sqrt(0.75), 0]],
    "L-shape": [[0.0, 0, 0], [S, 0, 0], [0.0, S, 0]],
}


def _unequal() -> tuple[np.ndarray, np.ndarray]:
    """Four spheres of radii 0.5..1.4 in general 3-D position (gaps 0.3..1.4)."""
    centres = np.array([[0.0, 0, 0], [2.2, 0.4, -0.3], [0.5, 2.4, 0.6], [1.9, 1.6, 2.1]])
    return centres, np.array([1.0, 0.9, 1.4, 0.5])


def _velocity(n: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=3 * n)


def _energy(radii, P, V, L) -> float:
    A = manybody.evaluate(RHO, radii, P, V, L)[0]
    return 0.5 * V @ A @ V


@pytest.mark.parametrize("name", list(TRIPLES))
def test_A_matches_the_numpy_multipole_solver_at_the_same_degree(name: str) -> None:
    """Same truncated system, solved by block Gauss-Seidel here and by dense LU there."""
    centres = np.array(TRIPLES[name])
    for L in (3, 7):
        A = manybody.evaluate(RHO, np.ones(3), centres, np.zeros(9), L)[0]
        ref = multipole.added_mass_at(centres, np.ones(3), L, rho=RHO)
        assert np.abs(A - ref).max() < 1e-10 * np.abs(ref).max()
        assert np.array_equal(A, A.T)


def test_unequal_radii_match_the_numpy_solver_and_its_gradient() -> None:
    """Four unequal spheres: A, and g against multipole.added_mass_gradient's dA/dP contracted
    as g = -(sum_p V_p dA/dP_p) V + 1/2 V.(dA/dP) V."""
    centres, radii = _unequal()
    V = _velocity(4)
    L = 6
    A, g, _ = manybody.evaluate(RHO, radii, centres, V, L)
    A_ref, dA = multipole.added_mass_gradient(centres, radii, L, rho=RHO)
    g_ref = -np.einsum("p,pab,b->a", V, dA, V) + 0.5 * np.einsum("pab,a,b->p", dA, V, V)
    assert np.abs(A - A_ref).max() < 1e-10 * np.abs(A_ref).max()
    assert np.abs(g - g_ref).max() < 1e-10 * np.abs(g_ref).max()


@pytest.mark.parametrize("name", list(TRIPLES))
def test_three_spheres_converge_to_the_issue_tolerance(name: str) -> None:
    """Issue 11: the full 9 x 9 A to 1e-6 of its largest entry, at the degree the plugin picks
    for that tolerance (the solve with the pairs' near field, kernel.near_field), against the
    plain numpy solver 10 degrees higher."""
    centres = np.array(TRIPLES[name])
    L = near_field.degree_for_tolerance(centres, np.ones(3), 1e-6)
    A = near_field.evaluate(RHO, np.ones(3), centres, np.zeros(9), L, 1e-6)[0]
    ref = multipole.added_mass_at(centres, np.ones(3), L + 10, rho=RHO)
    assert np.abs(A - ref).max() < 1e-6 * np.abs(ref).max()
    assert np.abs(A - ref).max() > 1e-13 * np.abs(ref).max()  # L is not far beyond the need


@pytest.mark.parametrize("name", ["triangle", "unequal"])
def test_g_is_the_finite_difference_force_of_the_energy(name: str) -> None:
    """g = -(dA/dt) V + dT/dP with dT/dP by central differences of T(P) = 1/2 V.A(P) V and
    (dA/dt) V by central differences of A along P + t V (Richardson, step h and h/2)."""
    if name == "unequal":
        centres, radii = _unequal()
    else:
        centres, radii = np.array(TRIPLES[name]), np.ones(3)
    P = centres.ravel()
    n = len(radii)
    V = _velocity(n)
    L = 5
    g = manybody.evaluate(RHO, radii, P, V, L)[1]

    def fd(f, h):
        d1 = (f(h) - f(-h)) / (2 * h)
        d2 = (f(h / 2) - f(-h / 2)) / h
        return (4 * d2 - d1) / 3

    h = 1e-3
    dT = np.array([
        fd(lambda t, k=k: _energy(radii, P + t * np.eye(3 * n)[k], V, L), h) for k in range(3 * n)
    ])  # fmt: skip
    dA_dt = fd(lambda t: manybody.evaluate(RHO, radii, P + t * V, V, L)[0], h)
    g_fd = -dA_dt @ V + dT
    assert np.abs(g - g_fd).max() < 1e-8 * np.abs(g_fd).max()
    assert abs(dT.reshape(n, 3).sum(axis=0)).max() < 1e-9 * np.abs(dT).max()  # translation


@pytest.mark.parametrize("ratio", [1.0, 0.5])
def test_two_spheres_agree_with_the_coaxial_solver(ratio: float) -> None:
    """At d = 1.05 (a + b) on an oblique axis: the same truncation as coaxial's at degree L
    (to round-off), and the converged pair to 1e-6 at L = 30."""
    Ra, Rb = 1.0, ratio
    e = np.array([0.3, -0.5, 0.81])
    e /= np.linalg.norm(e)
    d = 1.05 * (Ra + Rb)
    c0 = np.array([0.2, 1.0, -0.4])
    centres = np.array([c0, c0 + d * e])
    L = 30
    A = manybody.evaluate(RHO, [Ra, Rb], centres, np.zeros(6), L)[0]
    Pe, eye = np.outer(e, e), np.eye(3)
    isolated = np.diag(np.repeat([2 / 3 * math.pi * RHO * R**3 for R in (Ra, Rb)], 3))

    def blocks(a1, a2, cx, b1, b2, cy):
        S1, S2 = b1 * eye + (a1 - b1) * Pe, b2 * eye + (a2 - b2) * Pe
        C = cy * eye + (cx - cy) * Pe
        return isolated + RHO * np.block([[S1, C], [C, S2]])

    same_L = blocks(*coaxial.excess_at(L, Ra, Rb, d))
    converged = coaxial.pair_excess(Ra, Rb, d, rho=1.0, tol=1e-12)
    exact = blocks(*converged.values())
    assert np.abs(A - same_L).max() < 1e-10 * np.abs(same_L).max()
    assert np.abs(A - exact).max() < 1e-6 * np.abs(exact).max()


def test_rotating_and_translating_the_spheres_rotates_A_and_g() -> None:
    centres, radii = _unequal()
    V = _velocity(4)
    L = 5
    A, g, _ = manybody.evaluate(RHO, radii, centres, V, L)
    rng = np.random.default_rng(11)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1
    shift = rng.normal(size=3)
    big = np.kron(np.eye(4), Q)
    A2, g2, _ = manybody.evaluate(RHO, radii, centres @ Q.T + shift, big @ V, L)
    assert np.abs(A2 - big @ A @ big.T).max() < 1e-11 * np.abs(A).max()
    assert np.abs(g2 - big @ g).max() < 1e-11 * np.abs(g).max()
    # renumbering the spheres renumbers A
    order = [2, 0, 3, 1]
    perm = np.concatenate([np.arange(3 * s, 3 * s + 3) for s in order])
    A3 = manybody.evaluate(RHO, radii[order], centres[order], V[perm], L)[0]
    assert np.abs(A3 - A[np.ix_(perm, perm)]).max() < 1e-11 * np.abs(A).max()


def test_warm_start_along_a_path_gives_the_cold_answer() -> None:
    """The scratch carries solutions between calls (secant start); the answer must not depend
    on it, and the warm calls need fewer sweeps."""
    centres = np.array(TRIPLES["triangle"])
    V = _velocity(3)
    L = 7
    scratch = manybody.manybody_scratch(3, L)
    A, g = np.zeros((9, 9)), np.zeros(9)
    for k in range(6):
        P = centres.ravel() + 0.01 * k * V
        assert manybody.manybody_terms(RHO, np.ones(3), P, V, L, A, g, scratch, *NO_REDUCTION) == -1
        warm = scratch[3]
        A_cold, g_cold, cold = manybody.evaluate(RHO, np.ones(3), P, V, L)
        assert np.abs(A - A_cold).max() < 1e-12 * np.abs(A_cold).max()
        assert np.abs(g - g_cold).max() < 1e-11 * np.abs(g_cold).max()
    assert warm < cold
    # a scratch reused at another degree rebuilds its tables
    big = manybody.manybody_scratch(3, 9)
    A4 = manybody.evaluate(RHO, np.ones(3), P, V, 4, scratch=big)[0]
    assert np.abs(A4 - manybody.evaluate(RHO, np.ones(3), P, V, 4)[0]).max() == 0.0


def test_coincident_centres_name_the_pair() -> None:
    centres = np.array([[0.0, 0, 0], [3.0, 0, 0], [3.0, 0, 0]])
    A, g = np.zeros((9, 9)), np.zeros(9)
    scratch = manybody.manybody_scratch(3, 3)
    P, V = centres.ravel(), np.zeros(9)
    status = manybody.manybody_terms(RHO, np.ones(3), P, V, 3, A, g, scratch, *NO_REDUCTION)
    assert status == 2  # pairs (0,1), (0,2), (1,2)
    with pytest.raises(ValueError, match="spheres 1 and 2"):
        manybody.evaluate(RHO, np.ones(3), centres, np.zeros(9), 3)


_PLAIN = """
import numpy as np
from hydro_plugin.exact import multipole
from hydro_plugin.kernel import manybody, near_field

assert type(manybody.manybody_terms).__name__ == "function"
c = np.array([[0.0, 0, 0], [2.5, 0, 0], [0.0, 2.5, 0.3]])
V = np.arange(9.0) / 9
A, g, _ = manybody.evaluate(1.0, np.ones(3), c, V, 2)
A_ref, dA = multipole.added_mass_gradient(c, np.ones(3), 2)
g_ref = -np.einsum("p,pab,b->a", V, dA, V) + 0.5 * np.einsum("pab,a,b->p", dA, V, V)
print(np.abs(A - A_ref).max() / np.abs(A_ref).max(), np.abs(g - g_ref).max() / np.abs(g_ref).max())
"""


def test_the_same_source_runs_as_plain_python() -> None:
    """NUMBA_DISABLE_JIT=1 (tests/test_jit_disabled.py's rule): one small case, fresh process."""
    err_A, err_g = plain_python_errors(_PLAIN)
    assert err_A < 1e-12 and err_g < 1e-12
