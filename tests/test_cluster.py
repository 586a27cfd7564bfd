"""The matrix-free solver for clusters (hydro_plugin.exact.cluster): pairs translated along their
own axis by rotating the harmonics, so that degrees in the hundreds are affordable.

Specifications: the harmonics rotate as the solver assumes; at a fixed degree it is the dense
solver (multipole) for spheres in general position and the chain's coaxial solver for a tilted
line of touching spheres (where the rotations are not the identity); rotating the configuration
rotates A; extrapolated, touching equal spheres give the zeta(3) closed forms; bad input is
refused by name.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.special import zeta

from hydro_plugin.exact import chain, cluster, multipole


def _rotation_about_y(b: float) -> np.ndarray:
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_harmonics_rotate_about_y_by_the_solvers_matrices() -> None:
    """Y_n(Ry(b) u) = W_n(b) Y_n(u) for every degree to 12, random u and b, the harmonics
    evaluated directly (multipole's Legendre table)."""
    rng = np.random.default_rng(4)
    L = 12
    for _ in range(4):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        b = float(rng.uniform(-math.pi, math.pi))
        y, y_rot = cluster.harmonics(L, u), cluster.harmonics(L, _rotation_about_y(b) @ u)
        for n in range(L + 1):
            part = slice(L - n, L + n + 1)
            assert np.abs(y_rot[n, part] - cluster.rotation_y(n, b) @ y[n, part]).max() < 1e-13


def test_at_a_fixed_degree_it_is_the_dense_solver() -> None:
    """Three spheres of radii 1, 0.8, 1.1 in general position at L = 8: multipole's dense
    system, to round-off."""
    centres = np.array([[0.0, 0.0, 0.0], [2.3, 0.4, -0.2], [0.9, 2.2, 0.7]])
    radii = np.array([1.0, 0.8, 1.1])
    A = cluster.cluster_added_mass_at(centres, radii, 8)[0]
    B = multipole.added_mass_at(centres, radii, 8)
    assert np.abs(A - B).max() < 1e-13 * np.abs(B).max()


@pytest.mark.parametrize("tilt", [0.0, 1e-9, 3e-8, math.pi - 1e-9])
def test_a_pair_on_or_near_the_z_axis_is_the_dense_solver(tilt: float) -> None:
    """Two unequal spheres whose line of centres is the z axis or tilted off it by as little as
    1e-9 rad (near +z and near -z): multipole's dense system at L = 8 to round-off (the pair's
    polar angle taken by acos lost sqrt(eps) there: 3e-10)."""
    q = 2.5 * np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    centres, radii = np.array([[0.0, 0.0, 0.0], q]), np.array([1.0, 0.6])
    A = cluster.cluster_added_mass_at(centres, radii, 8)[0]
    B = multipole.added_mass_at(centres, radii, 8)
    assert np.abs(A - B).max() < 1e-14 * np.abs(B).max()


def test_one_sphere_alone_has_the_isolated_added_mass() -> None:
    A = cluster.cluster_added_mass_at(np.zeros((1, 3)), np.array([1.5]), 4)[0]
    assert np.array_equal(A, np.eye(3) * (2.0 / 3.0) * math.pi * 1.5**3)


def test_an_unconverged_solve_raises_instead_of_returning() -> None:
    """GMRES on a singular operator (a column of B outside its range) and a solve allowed too
    few products: RuntimeError, never a silently wrong X."""
    D = np.diag([1.0, 2.0, 0.0])
    with pytest.raises(RuntimeError, match="did not reach"):
        cluster._block_gmres(lambda X: D @ X, np.array([[1.0], [1.0], [1.0]]), 1e-10)
    D = np.diag(np.linspace(1.0, 100.0, 40))
    B = np.ones((40, 2))
    with pytest.raises(RuntimeError, match="did not reach"):
        cluster._block_gmres(lambda X: D @ X, B, 1e-12, restart=2, cycles=3)
    X = cluster._block_gmres(lambda X: D @ X, B, 1e-12)[0]  # enough products: converged
    assert np.abs(D @ X - B).max() < 1e-11


@pytest.mark.parametrize("gap", [0.1, 0.0])
def test_a_tilted_line_is_the_chains_coaxial_solve(gap: float) -> None:
    """Three unit spheres on a line tilted out of every coordinate plane, at L = 40: exact.chain
    at the same degree (its system has no rotation), at a gap and touching."""
    e = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)
    centres = np.outer([0.0, 2.0 + gap, 4.0 + 2 * gap], e)
    A = cluster.cluster_added_mass_at(centres, np.ones(3), 40)[0]
    B = chain.chain_added_mass_at(centres, np.ones(3), 40)
    assert np.abs(A - B).max() < 1e-11 * np.abs(B).max()


def test_rotating_the_cluster_rotates_A() -> None:
    """An L-shape of unequal spheres 0.05 R apart at L = 24, and the same rotated by a random
    Q: A(Q c) = (1 x Q) A(c) (1 x Q)^T (the fluid has no preferred direction)."""
    radii = np.array([1.0, 0.7, 1.2])
    centres = np.array([[0.0, 0.0, 0.0], [1.75, 0.0, 0.0], [1.75, 1.95, 0.0]])
    Q = Rotation.random(random_state=7).as_matrix()
    A = cluster.cluster_added_mass_at(centres, radii, 24)[0]
    A_rot = cluster.cluster_added_mass_at(centres @ Q.T, radii, 24)[0]
    big = np.kron(np.eye(3), Q)
    assert np.abs(A_rot - big @ A @ big.T).max() < 1e-12 * np.abs(A).max()


@pytest.mark.slow
def test_two_touching_equal_spheres_extrapolate_to_the_zeta3_closed_forms() -> None:
    """Two touching unit spheres on a tilted axis, extrapolated from degrees 36 to 144: along
    the line Cs + Cc = (9/8) zeta(3) - 1 and Cs - Cc = (3/2) zeta(3) - 1 (units of rho x the
    sphere's volume), to 1e-7."""
    e = np.array([0.3, -0.4, 0.866])
    e /= np.linalg.norm(e)
    A, error = cluster.cluster_added_mass(np.outer([0.0, 2.0], e), np.ones(2))
    volume = 4.0 * math.pi / 3.0
    Cs, Cc = e @ A[:3, :3] @ e / volume, e @ A[:3, 3:] @ e / volume
    z3 = float(zeta(3))
    assert abs((Cs + Cc) - (9 / 8 * z3 - 1)) < 1e-7 and abs((Cs - Cc) - (3 / 2 * z3 - 1)) < 1e-7
    assert error < 1e-6


@pytest.mark.slow
def test_a_touching_tilted_line_extrapolates_to_the_chains_converged_solve() -> None:
    """Three touching unit spheres on a tilted line, extrapolated from degrees 36 to 144 (the
    default): exact.chain extrapolated from degrees to 800 (about 1e-10), to 1e-7 of A's largest
    entry, and the estimate says as much (measured: 2.3e-8, estimate 2.8e-8). About 4 min."""
    e = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)
    centres = np.outer([0.0, 2.0, 4.0], e)
    A, error = cluster.cluster_added_mass(centres, np.ones(3))
    B = chain.chain_added_mass(centres, np.ones(3))[0]
    true = np.abs(A - B).max() / np.abs(B).max()
    assert true < 1e-7 and error < 1e-7 and true < 3 * error, (true, error)


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["triangle", "L-shape"])
def test_touching_clusters_off_a_line_extrapolate_consistently(shape: str) -> None:
    """A touching equilateral triangle and L of unit spheres (periods 6 and 4 of the degree's
    error, both sampled at one phase by multiples of 12): the fit's own estimate (twice its
    change without the two highest degrees) below 1e-7 (measured 1e-8 and 3e-9), and the
    symmetric A positive definite. About 5 min each."""
    rows = {"triangle": [[0, 0, 0], [1, 0, 0], [0.5, 0.5 * math.sqrt(3), 0]],
            "L-shape": [[0, 0, 0], [1, 0, 0], [1, 1, 0]]}  # fmt: skip
    A, error = cluster.cluster_added_mass(2.0 * np.array(rows[shape], float), np.ones(3))
    assert error < 1e-7, error
    assert np.linalg.eigvalsh(A).min() > 0


@pytest.mark.parametrize(
    ("centres", "radii", "message"),
    [
        ([[0, 0, 0], [1.9, 0, 0]], [1.0, 1.0], "spheres 0 and 1 overlap"),
        ([[0, 0, 0], [3, 0, 0]], [1.0, -1.0], "sphere 1: radius -1.0 is not a positive"),
        ([[0, 0, 0], [3, 0, 0]], [1.0], r"centres must be \(N, 3\) and radii \(N,\)"),
        (np.zeros((0, 3)), [], r"N >= 1"),
        ([[0, 0, 0], [2 * (1 - 1e-11), 0, 0]], [1.0, 1.0], "overlap by 1e-11 of R_0 \\+ R_1"),
        ([[0, 0, 0], [np.nan, 0, 0]], [1.0, 1.0], "centres must be finite"),
    ],
)
def test_bad_input_is_refused_naming_it(centres, radii, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cluster.cluster_added_mass_at(np.array(centres, float), np.array(radii, float), 4)


@pytest.mark.parametrize("L", [0, -1, 4.0])
def test_a_degree_that_is_not_a_positive_integer_is_refused(L) -> None:
    with pytest.raises(ValueError, match="the degree L must be an integer >= 1"):
        cluster.cluster_added_mass_at(np.array([[0.0, 0, 0], [3, 0, 0]]), np.ones(2), L)
    with pytest.raises(ValueError, match="L_max and step must be integers >= 1"):
        cluster.cluster_added_mass(np.array([[0.0, 0, 0], [3, 0, 0]]), np.ones(2), step=L)
