"""A close pair's high degrees reduced in the compiled solve (kernel.reduction, issue 11).

Specifications: the tabulated covariant form of the reduction is the numpy reference's
rotated Schur complement in every direction and radius ratio (with it, three spheres at contact
meet 1e-6 at L = 12: tests/test_close_pairs.py); forces stay the derivatives of the energy
where the reduction is switched off; and where no pair is close the solve is the one without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydro_plugin.exact import close_pairs
from hydro_plugin.kernel import near_field, reduction
from hydro_plugin.kernel.manybody import SOLVE_TOL, evaluate_with
from hydro_plugin.kernel.manybody_tables import irregular_table, table_size
from hydro_plugin.kernel.reduction_tables import (
    EPS0,
    TAPER,
    _weighted_size,
    drop_for,
    pair_degree,
    reach,
    reduction_table,
)


def _directions() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = [np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]),
           np.array([math.sin(1e-9), 0.0, math.cos(1e-9)])]  # fmt: skip
    for _ in range(2):
        e = rng.normal(size=3)
        out.append(e / np.linalg.norm(e))
    return out


@pytest.mark.parametrize(("R_i", "R_j"), [(1.0, 0.7), (0.5, 1.0)])
def test_the_tabulated_reduction_is_the_rotated_schur_complement(R_i: float, R_j: float) -> None:
    """reduction.fill (the t_N tables and the covariant operators O_N) against
    close_pairs (the pair-frame Schur complement at the pair degree, rotated by the harmonics'
    rotation matrix D^-1 C D), L = 6: every block (i-i, i-j, j-j) to 2e-8 of the largest entry
    of C, at contact (held), at gaps 3e-5 and 0.013 of R_i + R_j and where the switch-off
    starts, along the axis, against it, 1e-9 rad off it and in two random directions. And
    D_i C^{ii} is symmetric (the symmetry of D S the solve relies on) to 1e-12."""
    L = 6
    K = L * (L + 2)
    a = round(R_i / (R_i + R_j), 12)
    red = reduction.pack([R_i, R_j], L, drop_for(1e-8))
    assert red[5] >= 0 and np.array_equal(red[int(red[5]) :], reduction_table(a, L, drop_for(1e-8)))
    F = int(red[1])
    t, dt, u, du = (np.zeros(3 * F) for _ in range(4))
    Y = np.zeros(2 * table_size(L))
    degree = np.concatenate([[n] * (2 * n + 1) for n in range(1, L + 1)])
    weight = np.concatenate([[1.0] + [2.0] * (2 * n) for n in range(1, L + 1)])
    D_i = weight * (degree + 1.0) / degree * R_i
    worst = 0.0
    start_off = math.exp(red[int(red[5]) + 3] - TAPER) - EPS0
    for eps in (0.0, 3e-5, 0.013, start_off):
        d = (R_i + R_j) * (1.0 + eps)
        C = close_pairs._pair_correction(L, pair_degree(L), R_i, R_j, d)
        scale = np.abs(C).max()
        assert reduction.functions(red, 0, R_i + R_j, d, t, dt)
        reduction.to_u(red, d, t, dt, u, du)
        for e in _directions():
            irregular_table(L, *(d * e), Y)
            blocks = [np.zeros((K, K)) for _ in range(3)]
            reduction.fill(red, u, Y, *blocks)
            Dm = close_pairs.harmonic_rotation(L, close_pairs._to_pair_frame(e))
            Dinv = np.linalg.inv(Dm)
            for mine, (r, c) in zip(blocks, ((0, 0), (0, 1), (1, 1)), strict=True):
                ref = Dinv @ C[r * K : (r + 1) * K, c * K : (c + 1) * K] @ Dm
                worst = max(worst, float(np.abs(mine - ref).max() / scale))
            DC = D_i[:, None] * blocks[0]
            assert np.abs(DC - DC.T).max() < 1e-12 * np.abs(DC).max()
    print(f"radii {R_i}, {R_j}: tabulated against rotated, {worst:.1e} of the largest entry")
    assert worst < 2e-8


def test_forces_are_the_derivatives_of_the_energy_where_the_reduction_switches_off() -> None:
    """Pair (0, 1) at a gap in the middle of the switch-off (radii 1 and 0.7, L = 7, tolerance
    1e-8), a third sphere near: g = -(dA/dt) V + dT/dP against central differences of
    T = 1/2 V.A(P) V and of A along P + t V, to 1e-8 of the largest term."""
    radii = np.array([1.0, 0.7, 1.0])
    L, tol, h = 7, 1e-8, 1e-6
    x_hi = reduction_table(round(1.0 / 1.7, 12), L, drop_for(tol))[3]
    eps = math.exp(x_hi - 0.5 * TAPER)
    d = 1.7 * (1.0 + eps)
    P = np.array([0.0, 0, 0, d, 0, 0, 0.5 * d, 2.2, 0.4])
    V = np.random.default_rng(5).normal(size=9)

    def A_at(Q):
        return near_field.evaluate(1.0, radii, Q, V, L, tol)[0]

    A, g, _ = near_field.evaluate(1.0, radii, P, V, L, tol)
    dT = np.zeros(9)
    for k in range(9):
        step = np.zeros(9)
        step[k] = h
        dT[k] = 0.5 * V @ (A_at(P + step) - A_at(P - step)) @ V / (2 * h)
    expected = -(A_at(P + h * V) - A_at(P - h * V)) / (2 * h) @ V + dT
    error = np.abs(g - expected).max() / np.abs(expected).max()
    print(f"gap {eps:.3f} (R_i + R_j): force against differences of the energy {error:.1e}")
    assert error < 1e-8


def test_where_no_pair_is_close_the_solve_is_the_one_without_reduction() -> None:
    """Three spheres 2.5 R apart at L = 9 and tolerance 1e-6 (the issue's triangle): no pair is
    inside its reduction's range, and A and g are those of the solve with every pair's table
    removed, to the last bit."""
    radii = np.ones(3)
    P = np.array([0.0, 0, 0, 2.5, 0, 0, 1.25, 2.165, 0])
    V = np.random.default_rng(6).normal(size=9)
    near = near_field.pack(radii, 9, 1e-6)
    bare = near.copy()
    start = int(bare[3])
    bare[start + 5 : start + 5 + int(bare[start + 4])] = -1.0
    out = []
    for packed in (near, bare):
        scratch = np.zeros(int(near_field.scratch_size(3, 9)))
        out.append(evaluate_with(near_field.corrected_terms, 1.0, radii, P, V, 9, scratch,
                                 SOLVE_TOL, packed))  # fmt: skip
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


@pytest.mark.parametrize("a", [0.5, round(1.0 / 1.7, 12)])
def test_the_reach_is_where_the_weighted_size_falls_below_the_drop(a: float) -> None:
    """reach: the first of the gaps 1e-3 x 1.25^k at which C's weighted size is below drop,
    so below it there and still above one step nearer (L = 6, 9; tolerances 1e-6 and 1e-8)."""
    for L in (6, 9):
        for tol in (1e-6, 1e-8):
            drop, eps = drop_for(tol), reach(a, L, drop_for(tol))
            size = [_weighted_size(L, pair_degree(L), a, 1.0 - a, 1.0 + e)
                    for e in (eps / 1.25, eps)]  # fmt: skip
            assert size[1] < drop <= size[0], (L, tol, eps, size)


def test_the_degree_search_sees_the_runs_inertia() -> None:
    """The degree's choice at qpos0 evaluates A there with each close pair's functions at its
    own gap (reduction_tables.point_table, no spline): the same A as the run's tables give at
    that configuration, to their interpolation error (1e-10 of A's largest entry), for unequal
    radii at contact, near it and at a gap of 0.1."""
    radii = np.array([1.0, 1.0, 0.6])
    V = np.zeros(9)
    for gap in (0.0, 0.01, 0.1):
        d = 2.0 + gap
        P = np.array([0.0, 0, 0, d, 0, 0, d + 1.6 + gap, 0.3, 0.1])
        for L in (6, 9):
            search = near_field.evaluate(1.0, radii, P, V, L, 1e-8, centres=P)[0]
            run = near_field.evaluate(1.0, radii, P, V, L, 1e-8)[0]
            error = np.abs(search - run).max() / np.abs(run).max()
            assert error < 1e-10, (gap, L, error)
