"""A converged reference for three or more spheres down to contact (hydro_plugin.exact.close_pairs,
issue 11): each close pair's high degrees eliminated exactly, in the pair's frame.

Specified as physics: rotating the coordinates rotates the translation blocks (the harmonics'
rotation is right), in the pair's frame the equations keep the azimuthal order and are the
coaxial ones; two spheres are the converged pair at any degree, at contact the zeta(3) closed
forms; three spheres agree with the plain solver where it converges, and at contact the
reference converges in both degrees. Against it, the plugin's solve at contact is measured, and
the degree the plugin chooses at qpos0 is shown to meet the declared tolerance.
"""

from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
import pytest
from helpers import close_triple
from scipy.special import zeta
from test_exact_wall_manybody import walled

import hydro_plugin
from hydro_plugin.exact import chain, close_pairs, cluster, coaxial, multipole
from hydro_plugin.exact.near_field import pair_matrix
from hydro_plugin.kernel import manybody, near_field
from hydro_plugin.state import generalized_inertia
from mjcf.spring_spheres import spring_spheres_xml


def _relative(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.abs(A - B).max() / np.abs(B).max())


@pytest.mark.parametrize("direction", [(0.3, -1.1, 0.7), (0.0, 0.0, -1.0), (1e-9, 0.0, 1.0)])
def test_rotating_the_harmonics_rotates_the_translation_blocks(direction) -> None:
    """M^{ij}(Q) = D^-1 M^{ij}(R Q) D for the rotation R taking Q to z (D the harmonics'
    rotation), to 1e-12 of the block; and M^{ij}(d z) of order m is the coaxial system's."""
    L = 6
    Q = 2.7 * np.array(direction) / np.linalg.norm(direction)
    R = close_pairs._to_pair_frame(Q / np.linalg.norm(Q))
    assert np.allclose(R @ Q, [0.0, 0.0, 2.7], atol=1e-14) and np.allclose(R @ R.T, np.eye(3))
    D = close_pairs.harmonic_rotation(L, R)
    M = multipole._pair_block(L, 1.0, 0.6, Q)
    M_pair = multipole._pair_block(L, 1.0, 0.6, R @ Q)
    assert _relative(np.linalg.inv(D) @ M_pair @ D, M) < 1e-12
    n, m, part, *_ = multipole._layout(L)
    for order in range(L + 1):
        for p in (0, 1) if order else (0,):
            rows = np.flatnonzero((m == order) & (part == p))
            coax = coaxial._translation(order, L, 1.0, 0.6, 2.7)
            assert np.abs(M_pair[np.ix_(rows, rows)] - coax).max() < 1e-12 * np.abs(M).max()
            others = np.setdiff1d(np.arange(len(m)), rows)
            assert np.abs(M_pair[np.ix_(rows, others)]).max() < 1e-12 * np.abs(M).max()


@pytest.mark.parametrize("L", [2, 5])
def test_two_spheres_reduced_at_any_degree_are_the_converged_pair(L: int) -> None:
    """Radii 1 and 0.6 at gap 0.02 in a general direction: the reduced solve at degree L is the
    converged pair (pair_excess at 1e-12) to 1e-12 of the largest entry."""
    e = np.array([0.3, 1.0, 1.2]) / np.linalg.norm([0.3, 1.0, 1.2])
    radii = np.array([1.0, 0.6])
    d = 1.62
    A = close_pairs.reduced_added_mass([np.zeros(3), d * e], radii, L, 150, [(0, 1)], rho=1.3)
    excess = coaxial.pair_excess(1.0, 0.6, d, rho=1.3, tol=1e-12).values()
    converged = 1.3 * multipole._isolated(radii) + pair_matrix(excess, e)
    assert _relative(A, converged) < 1e-12


def test_two_touching_equal_spheres_are_the_zeta3_closed_forms() -> None:
    """At contact, in units of rho V: along the line Cs + Cc = (9/8) zeta(3) - 1 and
    Cs - Cc = (3/2) zeta(3) - 1 (issue 11), to 1e-8."""
    e = np.array([0.0, 0.6, 0.8])
    A = close_pairs.reduced_added_mass([np.zeros(3), 2.0 * e], np.ones(2), 4, 100, [(0, 1)])
    V = 4.0 / 3.0 * math.pi
    Cs, Cc = e @ A[:3, :3] @ e / V, e @ A[:3, 3:] @ e / V
    assert abs(Cs + Cc - (9 / 8 * zeta(3) - 1)) < 1e-8
    assert abs(Cs - Cc - (3 / 2 * zeta(3) - 1)) < 1e-8


@pytest.mark.parametrize("shape", ["line", "off-line"])
def test_three_spheres_reduced_are_the_plain_solvers_limit_where_it_converges(shape) -> None:
    """Gap 0.1 R: the reduced solve at L = 16 (pair reduced at 200) against the plain multipole
    solve at L = 30 (converged there to about 1e-9): within 3e-9 of the largest entry."""
    centres, radii = close_triple(0.1, shape), np.ones(3)
    plain = multipole.added_mass_at(centres, radii, 30)
    reduced = close_pairs.reduced_added_mass(centres, radii, 16, 200, [(0, 1)])
    assert _relative(reduced, plain) < 3e-9


@pytest.mark.parametrize("shape", ["line", "off-line"])
def test_at_contact_the_reduced_solve_converges_in_both_degrees(shape) -> None:
    """Spheres 0 and 1 touching: from (L, L_hi) = (16, 200) to (20, 400) and to (24, 400) A
    changes by less than 1e-7 of its largest entry (geometric in L, where the plain solve
    changes by 1e-3); the reference the plugin is measured against below."""
    centres, radii = close_triple(0.0, shape), np.ones(3)
    A = {k: close_pairs.reduced_added_mass(centres, radii, *k, [(0, 1)])
         for k in ((16, 200), (20, 400), (24, 400))}  # fmt: skip
    assert _relative(A[16, 200], A[20, 400]) < 1e-7
    assert _relative(A[24, 400], A[20, 400]) < 1e-8
    plain = manybody.evaluate(1.0, radii, centres.ravel(), np.zeros(9), 16)[0]
    assert _relative(plain, A[20, 400]) > 1e-3


@pytest.mark.parametrize(("shape", "at_9"), [("line", 1e-5), ("off-line", 3e-6)])
def test_the_plugins_solve_at_contact_meets_1e_6_at_degree_12(shape: str, at_9: float) -> None:
    """What the plugin's solve (many-body at L with each pair's high degrees reduced, plus each
    pair's converged coefficients) misses at contact, against the reduced reference at
    (20, 400): measured 8.3e-6 / 2.1e-6 (line / off-line) at L = 9 and 8.2e-7 / 3.9e-7 at
    L = 12 (before the kernel reduced the pairs: 1.7e-5 / 1.4e-4 at L = 9 and 9e-6 / 7e-5 at
    L = 12, falling only like L^-2.3; docs/exact.md)."""
    centres, radii = close_triple(0.0, shape), np.ones(3)
    reference = close_pairs.reduced_added_mass(centres, radii, 20, 400, [(0, 1)])
    errors = [
        _relative(near_field.evaluate(1.0, radii, centres.ravel(), np.zeros(9), L)[0], reference)
        for L in (9, 12)
    ]
    print(shape, " ".join(f"{x:.1e}" for x in errors))
    assert errors[0] < at_9 and errors[1] < 1e-6


def _fluid_inertia(m: mujoco.MjModel) -> np.ndarray:
    """generalized_inertia less MuJoCo's M at qpos0: the fluid's A on x, y, z sliders."""
    d = mujoco.MjData(m)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_forward(m, d)
    mujoco.mj_fullM(m, d, M)
    return generalized_inertia(m, d) - M


S = 2.5
QPOS0 = {
    "line": ([[0, 0, 0], [S, 0, 0], [2 * S, 0, 0]], None),
    "triangle": ([[0, 0, 0], [S, 0, 0], [S / 2, S * math.sqrt(3) / 2, 0]], None),
    "L-shape": ([[0, 0, 0], [S, 0, 0], [0, S, 0]], None),
    "gap 0.1": ([[0, 0, 0], [2.1, 0, 0], [4.6, 0, 0]], None),
    "chain, gaps 0.1": ([[0, 0, 0], [2.1, 0, 0], [4.2, 0, 0]], "chain"),
    "triangle, gaps 0.05": ([[0, 0, 0], [2.05, 0, 0], [1.025, 2.05 * math.sqrt(3) / 2, 0]],
                            "cluster"),  # fmt: skip
    "floor, h = 1.1": ([[0, 0, 1.1], [2.6, 0.3, 1.1]], "floor"),
    "floor, h = 1.02": ([[0, 0, 1.02], [2.6, 0.3, 1.02]], "floor"),
}


#: Where the degree search reaches the largest degree, 20, without showing the tolerance met,
#: which the model must say at load (a sphere with two close neighbours: docs/exact.md), and
#: whether A at L = 20 is then off by more than the tolerance: the chain's 1.5e-8 is, the
#: triangle's 1.4e-7 at 1e-6 is not (its changes with L oscillate, so the search cannot show
#: convergence; the warning says "may").
CAPPED = {("chain, gaps 0.1", 1e-8): True, ("triangle, gaps 0.05", 1e-6): False,
          ("triangle, gaps 0.05", 1e-8): True}  # fmt: skip


#: 1e-8 cases run with -m slow where 1e-6 shows the same (the default suite's time).
SLOW_AT_1E8 = {"line", "triangle", "L-shape", "gap 0.1", "triangle, gaps 0.05"}


@pytest.mark.parametrize(
    ("name", "tolerance"),
    [pytest.param(name, tol, marks=[pytest.mark.slow] if tol == 1e-8 and name in SLOW_AT_1E8
                  else []) for name in QPOS0 for tol in (1e-6, 1e-8)],
)  # fmt: skip
def test_the_degree_chosen_at_qpos0_meets_the_tolerance(name: str, tolerance: float) -> None:
    """The plugin's A at qpos0 (MJCF models, variant exact) against the converged reduced
    solve (close pairs, or each sphere and its image in the floor, reduced at degree 400; a
    chain: its coaxial solve, exact.chain; a triangle: the matrix-free solve at L = 72,
    exact.cluster): within the declared tolerance of its largest entry, or the model says at
    load that the largest degree may not meet it (CAPPED). Two spheres 0.02 R above a floor
    missed 1e-6 (1.6e-6 at L = 15) while the degree was chosen by the change from L - 1 alone,
    and needed more than L = 20 at 1e-8 before each pair (sphere and image) was reduced."""
    centres, wall = QPOS0[name]
    centres = np.array(centres, dtype=float)
    n = len(centres)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        if wall == "floor":
            m = walled(centres, tolerance)
        else:
            m = mujoco.MjModel.from_xml_string(spring_spheres_xml(centres, "exact", tolerance))
    capped = any("could not show tolerance" in str(w.message) and "L = 20" in str(w.message)
                 for w in record)  # fmt: skip
    if wall is None:
        reference = close_pairs.reduced_added_mass(centres, np.ones(n), 20, 400, [(0, 1)])
    elif wall == "chain":
        reference = chain.chain_added_mass(centres, np.ones(n))[0]
    elif wall == "cluster":  # converged at L = 72 (lam^(2L) below 1e-13 at these gaps)
        reference = cluster.cluster_added_mass_at(centres, np.ones(n), 72)[0]
    else:
        copies = np.vstack([centres, centres * [1.0, 1.0, -1.0]])
        mirror = np.vstack([np.eye(3 * n), np.kron(np.eye(n), np.diag([1.0, 1.0, -1.0]))])
        pairs = [(s, n + s) for s in range(n)]
        A2 = close_pairs.reduced_added_mass(copies, np.ones(2 * n), 20, 400, pairs)
        reference = 0.5 * mirror.T @ A2 @ mirror
    error = _relative(_fluid_inertia(m), reference)
    print(f"{name}, tolerance {tolerance:g}: L = {hydro_plugin.check(m).degree}, error {error:.1e}")
    if (name, tolerance) in CAPPED:
        assert capped and (error > tolerance) == CAPPED[name, tolerance], (capped, error)
    else:
        assert not capped and error < tolerance


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"pairs": [(0, 0)]}, r"pair \(0, 0\): two different sphere indices"),
        ({"pairs": [(0, 3)]}, r"pair \(0, 3\): two different sphere indices below 3"),
        ({"L": 6, "L_hi": 6}, "1 <= L < L_hi"),
        ({"radii": np.array([1.0, 0.0, 1.0])}, "sphere 1: radius 0.0 is not a positive"),
        ({"centres": np.zeros((3, 2))}, r"centres must be \(N, 3\)"),
        ({"centres": np.array([[0.0, 0, 0], [1.5, 0, 0], [5.0, 0, 0]])}, "spheres 0 and 1 overlap"),
    ],
)
def test_bad_input_is_refused_naming_it(kwargs: dict, message: str) -> None:
    args = {"centres": close_triple(0.5, "line"), "radii": np.ones(3), "L": 4, "L_hi": 40,
            "pairs": [(0, 1)]} | kwargs  # fmt: skip
    with pytest.raises(ValueError, match=message):
        close_pairs.reduced_added_mass(**args)


def test_a_sphere_in_two_reduced_pairs_is_refused() -> None:
    """A sphere between two close neighbours has one set of high degrees; two reduced pairs
    would each solve for it alone (at contact that does not converge): refused, naming it."""
    centres = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"sphere 1 is in reduced pairs \(0, 1\) and \(1, 2\)"):
        close_pairs.reduced_added_mass(centres, np.ones(3), 6, 50, [(0, 1), (1, 2)])


def test_spheres_so_far_apart_that_A_does_not_change_take_the_smallest_degree() -> None:
    """Four spheres 1e5 radii apart: A does not change from one degree to the next in floating
    point (changes exactly 0), and the model loads with L = 3 (it failed at init, dividing by a
    zero change)."""
    centres = [[0.0, 0.0, 0.0], [1e5, 0.0, 0.0], [2e5, 0.0, 0.0], [3e5, 0.0, 0.0]]
    m = mujoco.MjModel.from_xml_string(spring_spheres_xml(centres, "exact", 1e-8))
    mujoco.mj_step(m, mujoco.MjData(m))
    assert hydro_plugin.check(m).degree == 3


def _real_harmonics(top: int, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real spherical harmonics of degrees 0..top at the unit direction u, and their degrees."""
    P = multipole.legendre_table(top, float(u[2]), math.hypot(u[0], u[1]))
    phi = math.atan2(u[1], u[0])
    values, degrees = [], []
    for N in range(top + 1):
        values.append(P[N, 0])
        degrees.append(N)
        for m in range(1, N + 1):
            values += [P[N, m] * math.cos(m * phi), P[N, m] * math.sin(m * phi)]
            degrees += [N, N]
    return np.array(values), np.array(degrees)


def test_the_reduction_varies_with_direction_by_harmonics_of_degrees_n_plus_k_down_by_two() -> None:
    """The symmetry behind a rotation-free port (docs/exact.md): in the global frame each entry of
    the (n, n') block of C, as a function of the pair's direction, is a sum of spherical
    harmonics of degrees N = |n - n'|, |n - n'| + 2, ..., n + n' only (fitted over 243
    directions with degrees up to 8: the others below 1e-11 of the entry), and each block spans
    all of them (dimension sum (2N + 1)), one function of d per N."""
    L, top = 3, 8
    K = L * (L + 2)
    C = close_pairs._pair_correction(L, 60, 1.0, 0.6, 1.7)
    n_of = multipole._layout(L)[0]
    U = np.random.default_rng(0).normal(size=(3 * (top + 1) ** 2, 3))
    U /= np.linalg.norm(U, axis=1)[:, None]
    basis = np.array([_real_harmonics(top, u)[0] for u in U])
    degrees = _real_harmonics(top, U[0])[1]
    blocks = []
    for u in U:
        D = np.kron(np.eye(2), close_pairs.harmonic_rotation(L, close_pairs._to_pair_frame(u)))
        blocks.append(np.linalg.solve(D, C @ D))
    blocks = np.array(blocks)
    fit = np.linalg.lstsq(basis, blocks.reshape(len(U), -1), rcond=None)[0]
    assert np.abs(basis @ fit - blocks.reshape(len(U), -1)).max() < 1e-12 * np.abs(blocks).max()
    for a in range(2 * K):
        for b in range(2 * K):
            n, k = n_of[a % K], n_of[b % K]
            allowed = np.isin(degrees, np.arange(abs(n - k), n + k + 1, 2))
            size = np.abs(blocks[:, a, b]).max()
            assert np.abs(fit[~allowed, a * 2 * K + b]).max() <= 1e-11 * size, (a, b)
    for n, k in ((1, 1), (2, 1), (3, 2), (3, 3)):
        for s, t in ((0, 0), (0, 1), (1, 1)):
            rows = s * K + np.flatnonzero(n_of == n)
            cols = t * K + np.flatnonzero(n_of == k)
            values = blocks[:, rows][:, :, cols].reshape(len(U), -1)
            sv = np.linalg.svd(values, compute_uv=False)
            rank = int((sv > 1e-10 * sv[0]).sum())
            assert rank == sum(2 * N + 1 for N in range(abs(n - k), n + k + 1, 2)), (n, k, s, t)
