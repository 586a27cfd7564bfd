"""The pairs' exact near field in the many-body solve (hydro_plugin.kernel.near_field, issue 11):
three or more spheres down to contact.

Specified as physics: a pair alone at degree L is the same truncation as the general N-sphere
solver's (so the correction cancels exactly what the solve truncates for two spheres, at any L
and at contact); near contact the corrected solve converges to the independent converged
multipole solution far faster in L than the plain one; its forces are the derivatives of its
energy; and a run in which spheres come to near contact conserves energy and warns once.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import close_triple, energy_drift, plain_python_errors

import hydro_plugin
from hydro_plugin.exact import coaxial, multipole
from hydro_plugin.kernel import EXACT, near_field, pair_terms
from hydro_plugin.kernel.exact import pack
from hydro_plugin.state import linear_momentum
from mjcf.spring_spheres import spring_spheres_xml

RHO = 1.3


@pytest.mark.parametrize(("R_i", "R_j"), [(1.0, 1.0), (1.0, 0.5), (0.5, 1.0)])
def test_a_pair_alone_reduced_at_degree_L_is_its_truncation_at_the_pair_degree(R_i, R_j) -> None:
    """truncated_blocks (compiled: the coaxial system at L with the pair's tabulated reduction)
    against the numpy coaxial system at L_pair = pair_degree(L) (to 1e-9 of the largest entry
    of A, the isolated added mass included: the reduction is exact, its tables interpolate to
    about 1e-10 and are switched off below a tenth of the tolerance 1e-8), at contact, near
    it, at a gap of 0.1 and far, and its d-derivatives against central differences of that
    system (to 1e-6 of the largest; not at contact, where the tables are held)."""
    from hydro_plugin.exact.near_field import pair_matrix
    from hydro_plugin.kernel.reduction_tables import pair_degree

    e = np.array([0.6, 0.0, 0.8])
    for L in (3, 8):
        L_pair = pair_degree(L)
        near = near_field.pack([R_i, R_j], L, 1e-8)
        work = np.zeros(int(near_field.work_size(L)))
        for s in (1.0, 1.0005, 1.1, 6.0):
            d = s * (R_i + R_j)
            b = np.array(near_field.truncated_blocks(near, RHO, R_i, R_j, d, work, 0))
            A = pair_matrix(RHO * coaxial.excess_at(L_pair, R_i, R_j, d), e)
            mine = np.zeros((6, 6))
            for k, (r, c) in enumerate(((0, 0), (3, 3), (0, 3))):
                block = b[k] * np.eye(3) + b[3 + k] * np.outer(e, e)
                mine[r : r + 3, c : c + 3] = block
                mine[c : c + 3, r : r + 3] = block
            scale = np.abs(A).max() + RHO * 2 / 3 * math.pi * max(R_i, R_j) ** 3
            assert np.abs(mine - A).max() < 1e-9 * scale, (L, d)
            if s == 1.0:
                continue
            h = 1e-6 * (d - R_i - R_j)
            fd = coaxial.excess_at(L_pair, R_i, R_j, d + h)
            # (alpha_i, alpha_j, C_x, beta_i, beta_j, C_y)'
            fd = RHO * (fd - coaxial.excess_at(L_pair, R_i, R_j, d - h)) / (2 * h)
            ref = np.array([fd[3], fd[4], fd[5], fd[0] - fd[3], fd[1] - fd[4], fd[2] - fd[5]])
            assert np.abs(b[6:] - ref).max() < 1e-6 * np.abs(ref).max(), (L, d)


@pytest.mark.parametrize(("R_i", "R_j"), [(1.0, 1.0), (1.0, 0.5)])
def test_two_spheres_are_the_converged_table_at_any_degree_down_to_contact(R_i, R_j) -> None:
    """The corrected many-body solve of two spheres is the two-sphere exact variant (its table,
    held at contact) to round-off, A and the velocity force g, at L = 3 and 7: at a soft
    contact's overlap, at contact, near and far."""
    V = np.random.default_rng(1).normal(size=6)
    for s in (0.98, 1.0, 1.005, 1.2, 2.5):
        d = s * (R_i + R_j)
        P = np.array([0.0, 0.0, 0.0, 0.6 * d, 0.8 * d, 0.0])
        A_ref, g_ref = np.zeros((6, 6)), np.zeros(6)
        pair_terms(RHO, EXACT, np.array([R_i, R_j]), P, V, A_ref, g_ref, pack(R_i, R_j, 1e-8))
        for L in (3, 7):
            A, g, _ = near_field.evaluate(RHO, [R_i, R_j], P, V, L, 1e-8)
            assert np.abs(A - A_ref).max() < 1e-12 * np.abs(A_ref).max(), (s, L)
            assert np.abs(g - g_ref).max() < 1e-11 * np.abs(g_ref).max(), (s, L)


@pytest.mark.parametrize("shape", ["line", "off-line"])
def test_near_contact_the_corrected_solve_converges_far_faster(shape: str) -> None:
    """Gap 0.1 R between spheres 0 and 1: against the plain numpy solver at L = 30 (converged
    there to about 1e-9), the corrected kernel at L = 12 is within 3e-6 of the largest entry of
    A, ten times closer than the plain solve at that degree; and the kernel is the numpy
    reference of the corrected sum (exact.near_field) at the same L to 1e-8."""
    centres = close_triple(0.1, shape)
    radii = np.ones(3)
    P, V = centres.ravel(), np.zeros(9)
    converged = multipole.added_mass_at(centres, radii, 30, rho=RHO)
    scale = np.abs(converged).max()
    A = near_field.evaluate(RHO, radii, P, V, 12, 1e-10)[0]
    plain = multipole.added_mass_at(centres, radii, 12, rho=RHO)
    error, plain_error = (np.abs(X - converged).max() / scale for X in (A, plain))
    print(f"{shape}: L = 12, corrected {error:.1e}, plain {plain_error:.1e}")
    assert error < 3e-6 and plain_error > 10 * error
    reference = _every_pair_reduced(centres, radii, 12)
    assert np.abs(A - reference).max() < 1e-8 * scale


@pytest.mark.parametrize("shape", ["line", "off-line"])
def test_at_contact_the_solve_runs_and_settles_in_L(shape: str) -> None:
    """Spheres 0 and 1 touching, and overlapping by 0.01 R as in a soft contact: A is symmetric
    positive definite, and going from L = 8 to 16 changes the corrected A by less than 1e-3 of
    its largest entry where the plain solve changes by more than 5e-3 (its pair converges only
    like L^-2 there)."""
    radii = np.ones(3)
    for gap in (0.0, -0.01):
        P, V = close_triple(gap, shape).ravel(), np.zeros(9)
        A8, A16 = (near_field.evaluate(RHO, radii, P, V, L, 1e-8)[0] for L in (8, 16))
        plain8, plain16 = (
            hydro_plugin.kernel.manybody.evaluate(RHO, radii, P, V, L)[0] for L in (8, 16)
        )
        scale = np.abs(A16).max()
        change = np.abs(A16 - A8).max() / scale
        plain_change = np.abs(plain16 - plain8).max() / scale
        print(f"{shape}, gap {gap}: change from L = 8 to 16 {change:.1e}, plain {plain_change:.1e}")
        assert np.array_equal(A16, A16.T) and np.linalg.eigvalsh(A16).min() > 0
        assert change < 1e-3 and plain_change > 5e-3, (gap, change, plain_change)


def test_forces_are_the_derivatives_of_the_energy_near_contact() -> None:
    """Gap 0.02 R, off the line: g = -(dA/dt) V + dT/dP against central differences of
    T = 1/2 V.A(P) V and of A along P + t V, to 1e-8 of the largest term."""
    radii = np.array([1.0, 1.0, 0.7])
    P = close_triple(0.02, "off-line").ravel()
    V = np.random.default_rng(4).normal(size=9)
    L, h = 7, 1e-6

    def A_at(Q):
        return near_field.evaluate(RHO, radii, Q, V, L, 1e-8)[0]

    A, g, _ = near_field.evaluate(RHO, radii, P, V, L, 1e-8)
    dT = np.zeros(9)
    for k in range(9):
        step = np.zeros(9)
        step[k] = h
        dT[k] = 0.5 * V @ (A_at(P + step) - A_at(P - step)) @ V / (2 * h)
    dA_dt = (A_at(P + h * V) - A_at(P - h * V)) / (2 * h)
    expected = -dA_dt @ V + dT
    error = np.abs(g - expected).max() / np.abs(expected).max()
    print(f"force against finite differences of the energy: {error:.1e}")
    assert error < 1e-8


def test_a_run_to_near_contact_conserves_energy_and_warns_once(mujoco_warnings) -> None:
    """Three unit spheres on a line 2.5 R apart on springs; sphere 0 released at rest 0.45 R
    towards sphere 1 (gap 0.05 R): the total energy stays constant to 1e-9 (RK4, 200 steps)
    and the plugin warns once that the pair is closer than qpos0 allows for the tolerance."""
    xml = spring_spheres_xml(
        ((0.0, 0.0), (2.5, 0.0), (5.0, 0.0)), "exact", 1e-6, rho=1.0, axes="x", stiffness=3.0,
        integrator="RK4", timestep=2e-3,
    )  # fmt: skip
    m = mujoco.MjModel.from_xml_string(xml)
    assert hydro_plugin.check(m).manybody
    d = mujoco.MjData(m)
    d.qpos[0] = 0.45
    with pytest.warns(RuntimeWarning, match="closer than at qpos0"):
        drift = energy_drift(m, d, 200)
    print(f"energy drift / E0 {drift:.1e}")
    assert drift < 1e-9
    assert len(mujoco_warnings) == 1 and "'s0' and 's1'" in mujoco_warnings[0]


_PLAIN = """
import numpy as np
from hydro_plugin.kernel import EXACT, near_field, pair_terms
from hydro_plugin.kernel.exact import pack
from hydro_plugin.state import linear_momentum
P, V = np.array([0.0, 0, 0, 1.2, 1.6, 0]), np.arange(6.0) / 6
A, g, _ = near_field.evaluate(1.3, [1.0, 1.0], P, V, 2, 1e-6)
A_ref, g_ref = np.zeros((6, 6)), np.zeros(6)
pair_terms(1.3, EXACT, np.ones(2), P, V, A_ref, g_ref, pack(1.0, 1.0, 1e-6))
print(np.abs(A - A_ref).max() / np.abs(A_ref).max(), np.abs(g - g_ref).max() / np.abs(g_ref).max())
"""


def test_the_same_source_runs_as_plain_python() -> None:
    """NUMBA_DISABLE_JIT=1 (tests/test_jit_disabled.py's rule): two spheres at contact, the
    corrected solve against the table, in a fresh process."""
    err_A, err_g = plain_python_errors(_PLAIN)
    assert err_A < 1e-12 and err_g < 1e-12


def _collision(variant: str) -> tuple[float, np.ndarray, float]:
    """Three unit spheres on an x line (gaps 0.3 and 0.5 R), frictionless contacts (condim 1),
    sphere 0 sent at unit speed into sphere 1: (relative change of the momentum over 800 RK4
    steps, final velocities, deepest overlap / R)."""
    xml = spring_spheres_xml(
        ((0.0, 0.0), (2.3, 0.0), (4.8, 0.0)), variant, 1e-4, axes="x", integrator="RK4",
        timestep=2e-3,
    ).replace('contype="0" conaffinity="0"', 'contype="1" conaffinity="1" condim="1"')  # fmt: skip
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qvel[0] = 1.0
    mujoco.mj_forward(m, d)
    p0, deepest = linear_momentum(m, d)[0], 0.0
    for _ in range(800):
        mujoco.mj_step(m, d)
        gaps = np.diff(d.geom_xpos[:, 0]) - 2.0
        deepest = max(deepest, -float(gaps.min()))
    return abs(linear_momentum(m, d)[0] / p0 - 1.0), d.qvel.copy(), deepest


@pytest.mark.filterwarnings("ignore:fluid spheres")
def test_three_spheres_collide_through_contacts_as_with_the_paper(mujoco_warnings) -> None:
    """A collision cascade with MuJoCo's contacts (soft, so the spheres overlap a little): the
    exact run goes through both collisions as the paper's run does (momentum kept to 1e-4, no
    more lost than with the paper's coefficients), the momentum passes down the line (sphere 2
    ends the fastest), and the plugin warns once (the bound passes 10 x the tolerance)."""
    exact, v_exact, deepest = _collision("exact")
    paper, v_paper, _ = _collision("paper")
    print(f"momentum change exact {exact:.1e}, paper {paper:.1e}; deepest overlap {deepest:.4f} R")
    print("final velocities exact", v_exact, "paper", v_paper)
    assert 1e-3 < deepest < 0.05  # in contact
    assert exact < 1e-4 and exact < 2 * paper + 1e-9
    assert np.argmax(v_exact) == 2 and np.argmax(v_paper) == 2
    assert len(mujoco_warnings) == 1 and "'s0' and 's1'" in mujoco_warnings[0]


def test_a_far_third_sphere_leaves_the_touching_pairs_table() -> None:
    """Spheres 0 and 1 touching, sphere 2 at distance D: the 6 x 6 block of the touching pair
    differs from the two-sphere table at contact (the zeta(3)-checked values, tests/test_exact.py)
    by the third sphere's own effect, which falls like D^-6 (the order of its self terms and its
    three-body terms), the same at L = 6 and 10: the pair's near field does not depend on L."""
    table, g = np.zeros((6, 6)), np.zeros(6)
    P2 = np.array([0.0, 0, 0, 2.0, 0, 0])
    pair_terms(RHO, EXACT, np.ones(2), P2, np.zeros(6), table, g, pack(1.0, 1.0, 1e-8))
    scale = np.abs(table).max()
    diffs = {}
    for D in (8.0, 16.0):
        P = np.concatenate([P2, [1.0, D, 0.3]])
        for L in (6, 10):
            A = near_field.evaluate(RHO, np.ones(3), P, np.zeros(9), L, 1e-8)[0]
            diffs[D, L] = np.abs(A[:6, :6] - table).max() / scale
    print("touching pair against the table, (D, L):", diffs)
    assert 40 < diffs[8.0, 6] / diffs[16.0, 6] < 100  # D^-6: 64
    assert diffs[16.0, 6] < 3e-7
    for D in (8.0, 16.0):
        assert abs(diffs[D, 6] - diffs[D, 10]) < 0.05 * diffs[D, 10]


def _every_pair_reduced(centres, radii, L: int) -> np.ndarray:
    """The numpy reduced solve with each pair reduced at the kernel's pair degree."""
    from hydro_plugin.exact.close_pairs import reduced_added_mass
    from hydro_plugin.kernel.reduction_tables import pair_degree

    n = len(radii)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    return reduced_added_mass(centres, radii, L, pair_degree(L), pairs, RHO, shared=True)


@pytest.mark.parametrize("walls", [0, 2])
def test_unequal_radii_are_the_numpy_reference(walls: int) -> None:
    """Radii 0.5, 1.0, 0.7 (both orders of an unequal pair, so each table's swap is used), and
    radii 0.5, 1.0 beside a floor and a side wall (eight copies): the kernel's corrected A
    against exact.close_pairs.reduced_added_mass with every pair reduced (direct solves and
    rotations, no tables) at L = 4 and 7, to 1e-9 of the largest entry (the tables'
    interpolation at tolerance 1e-10)."""
    from hydro_plugin.kernel.manybody import SOLVE_TOL
    from hydro_plugin.kernel.walls import wall_manybody_terms
    from hydro_plugin.wall_images import images

    for L in (4, 7):
        if not walls:
            radii = np.array([0.5, 1.0, 0.7])
            centres = np.array([[0.0, 0, 0], [1.6, 0, 0], [0.8, 1.9, 0.3]])
            A = near_field.evaluate(RHO, radii, centres.ravel(), np.zeros(9), L, 1e-10)[0]
            reference = _every_pair_reduced(centres, radii, L)
        else:
            wall = np.array([0, 0, 0, 0, 0, 1.0, -1.5, 0, 0, 1.0, 0, 0])
            radii = np.array([0.5, 1.0])
            centres = np.array([[-0.8, 0.2, 0.75], [0.9, 0.1, 1.3]])
            copies, radii_c = images(centres, radii, wall)
            n, total = 2, 8
            A, g = np.zeros((6, 6)), np.zeros(6)
            radii2, P2, V2, g2 = (np.zeros(k * total) for k in (1, 3, 3, 3))
            A2 = np.zeros((3 * total, 3 * total))
            scratch = np.zeros(int(near_field.scratch_size(total, L)))
            near = near_field.pack(np.tile(radii, 4), L, 1e-10)
            status = wall_manybody_terms(
                RHO, radii, centres.ravel(), np.zeros(6), L, A, g, wall, radii2, P2, V2, A2, g2,
                scratch, SOLVE_TOL, near,
            )  # fmt: skip
            assert status == -1
            A2_ref = _every_pair_reduced(copies, radii_c, L)
            signs = [np.diag([1.0 - 2 * (c >> 1 & 1), 1.0, 1.0 - 2 * (c & 1)]) for c in range(4)]
            J = np.vstack([np.kron(np.eye(n), s) for s in signs])
            reference = J.T @ A2_ref @ J / 4
            assert np.abs(A2 - A2_ref).max() < 1e-9 * np.abs(A2_ref).max()
        assert np.abs(A - reference).max() < 1e-9 * np.abs(reference).max(), L


def test_spheres_far_inside_each_other_are_refused_not_nan() -> None:
    """Spheres 1 and 2 overlapping by 27 % of R_1 + R_2 (a reviewer's configuration): the solve
    at L = 6 ran its sweeps to an A of NaNs and returned it; it is refused naming the pair, with
    and without the pairs' near field, and the solve that follows from the same scratch starts
    cold and is finite."""
    radii = np.array([1.0, 0.6, 0.8])
    bad = np.array([[0.0, 0, 0], [-0.09145793, 2.48709185, -1.64120817], [0.3, 2.4, -0.7]])
    with pytest.raises(ValueError, match="spheres 1 and 2"):
        near_field.evaluate(RHO, radii, bad.ravel(), np.zeros(9), 6, 1e-8)
    from hydro_plugin.kernel.manybody import SOLVE_TOL, evaluate_with

    scratch = np.zeros(int(near_field.scratch_size(3, 6)))
    near = near_field.pack(radii, 6, 1e-8)
    good = np.array([[0.0, 0, 0], [0.0, 2.5, -1.7], [1.5, 2.4, 1.2]]).ravel()
    for packed in (near, np.zeros(0)):
        with pytest.raises(ValueError, match="spheres 1 and 2"):
            evaluate_with(near_field.corrected_terms, RHO, radii, bad.ravel(), np.zeros(9), 6,
                          scratch, SOLVE_TOL, packed)  # fmt: skip
        A = evaluate_with(near_field.corrected_terms, RHO, radii, good, np.zeros(9), 6, scratch,
                          SOLVE_TOL, packed)[0]  # fmt: skip
        assert np.all(np.isfinite(A))
    from hydro_plugin.kernel import manybody

    for overlap in (0.2, 0.3):  # the plain solve alone (a reviewer found NaNs there too)
        line = np.array([[0.0, 0, 0], [1.6 * (1.0 - overlap), 0, 0], [1.0, 2.5, 0.3]])
        with pytest.raises(ValueError, match="spheres 0 and 1"):
            manybody.evaluate(RHO, radii, line.ravel(), np.zeros(9), 6)
