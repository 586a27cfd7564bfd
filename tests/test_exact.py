"""The converged ideal-flow added mass (hydro_plugin.exact) against closed forms and physics.

Specifications: the zeta(3) closed forms of two equal spheres in contact and the paper's
truncated series there (issue 11); Lamb's far field (paper Eqs. 3 and 9, Lamb's 1/4 across,
the next self term 3 b^2/c^2); symmetry (A symmetric positive definite, swapping and rotating
the spheres, the body-frame cross blocks of two spheres vanish: docs/exact.md); the two
independent solvers agree (coaxial recursion, general translation theorem); convergence in L
(geometric at the limit-point rate, algebraic at contact); the three-sphere screening; the
tabulated interpolant against direct solves; dA/dP against finite differences of the energy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import zeta

from hydro_plugin import exact
from hydro_plugin.exact import coaxial, multipole, table
from hydro_plugin.kernel import coefficients

RHO = 1.3


def _volume(R: float) -> float:
    return 4.0 / 3.0 * math.pi * R**3


def _blocks_from_excess(p: coaxial.PairExcess, e: np.ndarray) -> np.ndarray:
    """The 6 x 6 excess of a pair built from its line-of-centres coefficients (Eq. 12 form)."""
    P, eye = np.outer(e, e), np.eye(3)
    S1 = p.beta_1 * eye + (p.alpha_1 - p.beta_1) * P
    S2 = p.beta_2 * eye + (p.alpha_2 - p.beta_2) * P
    C = p.C_y * eye + (p.C_x - p.C_y) * P
    return np.block([[S1, C], [C, S2]])


def _isolated(rho: float, radii) -> np.ndarray:
    return np.diag(np.repeat([2.0 / 3.0 * math.pi * rho * R**3 for R in radii], 3))


# --- two spheres in contact: closed forms --------------------------------------------------------


def test_contact_matches_the_zeta3_closed_forms() -> None:
    """Equal spheres in contact, units rho x (sphere volume): Cs + Cc = (9/8) zeta(3) - 1
    (moving together) and Cs - Cc = (3/2) zeta(3) - 1 (apart) along the line of centres."""
    R = 1.7
    c = exact.contact_excess(R, R, rho=RHO)
    unit = RHO * _volume(R)
    Cs, Cc = 0.5 + c.alpha_1 / unit, c.C_x / unit
    z3 = float(zeta(3))
    assert abs((Cs + Cc) - (9 / 8 * z3 - 1)) < 1e-12  # no gap flow: converges geometrically
    assert abs((Cs - Cc) - (1.5 * z3 - 1)) < 1e-8  # squeeze flow: extrapolated in L
    assert c.error < 1e-7
    assert abs(Cs - 0.57770) < 5e-6 and abs(Cc + 0.22539) < 5e-6  # the issue's rounding


def test_paper_truncation_at_contact_is_what_the_issue_states() -> None:
    """The paper's Eqs. 3 and 9 at contact: Cs = 0.52344, Cc = -0.1875 (same units); against
    the exact values the coupling is 17 % low and the self excess about a third."""
    R = 1.0
    unit = RHO * _volume(R)
    v = coefficients.pair_blocks(RHO, R, R, 2 * R, coefficients.PAPER)
    Cs_paper, Cc_paper = 0.5 + (v[0] + v[3]) / unit, (v[2] + v[5]) / unit
    assert abs(Cs_paper - 0.5234375) < 1e-12 and abs(Cc_paper + 0.1875) < 1e-12
    c = exact.contact_excess(R, R, rho=RHO)
    assert 0.16 < 1 - (Cc_paper * unit) / c.C_x < 0.18
    assert 0.25 < (Cs_paper - 0.5) * unit / c.alpha_1 < 0.36


# --- far field ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("Ra", "Rb"), [(1.0, 1.0), (1.0, 0.5), (0.5, 1.0)])
def test_far_field_is_lamb(Ra: float, Rb: float) -> None:
    """Coupling -N_x along and +N_x/2 across (Eqs. 3, 9) with corrections O(d^-6); self excess
    3 R1^3 R2^3/d^6 x isolated along (Eq. 3) with Lamb's next term, factor 1 + 3 b^2/c^2; Lamb's
    quarter of it across (Sec. 98), approached like c^-2."""
    rel = {}
    for c in (10.0, 20.0, 40.0):
        p = exact.pair_excess(Ra, Rb, c, rho=RHO, tol=1e-12)
        N_x = coefficients.N_x(RHO, Ra, Rb, c)
        alpha = coefficients.longitudinal_excess(RHO, Ra, Ra, Rb, c)
        rel[c] = (-p.C_x / N_x - 1, p.C_y / (N_x / 2) - 1, p.alpha_1 / alpha - 1,
                  p.beta_1 / (alpha / 4) - 1)  # fmt: skip
        assert abs(rel[c][2] * c**2 / (3 * Rb**2) - 1) < 0.3 * (10 / c) ** 1
    for k in (0, 1):  # couplings: relative corrections fall like c^-6
        assert 40 < rel[10.0][k] / rel[20.0][k] < 90
    ratio = rel[20.0][3] / rel[40.0][3]  # transverse self: like c^-2
    assert 3.6 < ratio < 4.4
    assert abs(rel[40.0][3]) < 0.01


def test_far_apart_A_is_the_isolated_added_masses() -> None:
    centres = np.array([[0.0, 0, 0], [300.0, 0, 0], [0, 0, 400.0]])
    radii = np.array([1.0, 2.0, 0.5])
    sol = exact.added_mass(centres, radii, rho=RHO, tol=1e-10)
    np.testing.assert_allclose(sol.A, _isolated(RHO, radii), rtol=0, atol=1e-6 * sol.A.max())


# --- the two solvers agree; symmetry --------------------------------------------------------------


def _random_unit(rng) -> np.ndarray:
    e = rng.normal(size=3)
    return e / np.linalg.norm(e)


@pytest.mark.parametrize("gap", [0.1, 0.5, 2.0])
def test_general_solver_matches_coaxial_for_two_spheres(gap: float) -> None:
    """Two independent translations (the coaxial recursion in the pair's frame and the general
    multipole-to-local theorem in an arbitrary frame) give the same A."""
    rng = np.random.default_rng(7)
    Ra, Rb = 1.0, 0.6
    e = _random_unit(rng)
    c0 = rng.normal(size=3)
    d = Ra + Rb + gap
    centres = np.array([c0, c0 + d * e])
    p = exact.pair_excess(Ra, Rb, d, rho=RHO, tol=1e-12)
    L = 32 if gap < 0.2 else 24
    A = exact.added_mass_at(centres, [Ra, Rb], L, rho=RHO)
    expected = _isolated(RHO, [Ra, Rb]) + _blocks_from_excess(p, e)
    assert np.abs(A - expected).max() < 1e-9 * np.abs(expected).max()


def _general_position(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    radii = rng.uniform(0.5, 1.5, size=n)
    centres = []
    while len(centres) < n:
        c = rng.uniform(-3.5, 3.5, size=3)
        if all(np.linalg.norm(c - q) > radii[len(centres)] + radii[k] + 0.6
               for k, q in enumerate(centres)):  # fmt: skip
            centres.append(c)
    return np.array(centres), radii


def test_A_is_symmetric_positive_definite_and_covariant() -> None:
    """A is the Hessian of the kinetic energy: symmetric as computed (before symmetrising,
    to the truncation), positive definite; renumbering, translating or rotating the spheres
    renumbers or rotates A."""
    rng = np.random.default_rng(11)
    centres, radii = _general_position(rng, 4)
    L = 12
    raw = multipole.added_mass_at(centres, radii, L, rho=RHO, symmetrize=False)
    A = multipole.added_mass_at(centres, radii, L, rho=RHO)
    assert np.abs(raw - raw.T).max() < 1e-6 * np.abs(A).max()
    assert np.linalg.eigvalsh(A).min() > 0
    perm = np.array([2, 0, 3, 1])
    idx = (3 * perm[:, None] + np.arange(3)).ravel()
    A_perm = multipole.added_mass_at(centres[perm], radii[perm], L, rho=RHO)
    np.testing.assert_allclose(A_perm, A[np.ix_(idx, idx)], rtol=0, atol=1e-13 * A.max())
    Rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    shifted = centres @ Rot.T + rng.normal(size=3)
    A_rot = multipole.added_mass_at(shifted, radii, L, rho=RHO)
    big = np.kron(np.eye(4), Rot)
    np.testing.assert_allclose(A_rot, big @ A @ big.T, rtol=0, atol=1e-12 * A.max())


def test_pair_blocks_swap_with_the_spheres() -> None:
    for d in (0.9, 1.5, 1.51, 2.3, 7.0):
        v = exact.exact_pair_blocks(RHO, 1.0, 0.5, d)
        w = exact.exact_pair_blocks(RHO, 0.5, 1.0, d)
        swap = [1, 0, 2, 4, 3, 5, 7, 6, 8, 10, 9, 11]
        assert [w[k] for k in swap] == list(v)


def _body_frame(e: np.ndarray) -> np.ndarray:
    """Rows e, f, g; in the plane z = 0, f = z x e is the paper's y^b (Fig. 9) and g = z."""
    f = np.cross([0.0, 0.0, 1.0], e) if abs(e[2]) < 1e-12 else np.cross(e, [0.3, -0.5, 0.8])
    f /= np.linalg.norm(f)
    return np.array([e, f, np.cross(e, f)])  # rows: e, f, g


@pytest.mark.parametrize("planar", [True, False])
def test_cross_blocks_vanish_for_two_spheres(planar: bool) -> None:
    """Item 4 of issue 11 (the paper's Sec. III.B question): in the frame of the line of
    centres every 3 x 3 block of A is diag(a, b, b); the x-y cross terms vanish to round-off
    at every truncation degree (symmetry argument in docs/exact.md)."""
    rng = np.random.default_rng(5 if planar else 6)
    Ra, Rb = 1.3, 0.7
    e = _random_unit(rng)
    if planar:
        e[2] = 0.0
        e /= np.linalg.norm(e)
    c0 = rng.normal(size=3)
    if planar:
        c0[2] = 0.0
    centres = np.array([c0, c0 + 2.3 * e])
    B = _body_frame(e)
    big = np.kron(np.eye(2), B)
    for L in (3, 10):
        A = multipole.added_mass_at(centres, [Ra, Rb], L, rho=RHO, symmetrize=False)
        body = big @ A @ big.T
        for i in range(2):
            for j in range(2):
                blk = body[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
                off = blk - np.diag(np.diag(blk))
                assert np.abs(off).max() < 1e-14 * np.abs(A).max()
                assert abs(blk[1, 1] - blk[2, 2]) < 1e-14 * np.abs(A).max()
                if planar:
                    assert abs(blk[0, 1]) < 1e-15 * np.abs(A).max()  # x^b - y^b


# --- convergence ----------------------------------------------------------------------------------


def test_convergence_in_L_is_geometric_at_the_limit_point_rate() -> None:
    """Separated spheres: the error of A falls like lam^(2L), lam from the limit points."""
    Ra, Rb, d = 1.0, 0.5, 1.65
    lam = coaxial.limit_ratio(Ra, Rb, d)
    ref = coaxial.excess_at(200, Ra, Rb, d)
    err = {L: np.abs(coaxial.excess_at(L, Ra, Rb, d) - ref).max() for L in (20, 30)}
    observed = (err[30] / err[20]) ** (1 / 10)
    assert abs(observed / lam**2 - 1) < 0.1


def test_convergence_at_contact_is_algebraic() -> None:
    """At contact the apart-moving (squeeze) mode converges like L^-2: doubling L divides the
    error by about four; the together mode needs no gap flow and converges geometrically."""
    z3 = float(zeta(3))
    unit = _volume(1.0)
    err = {}
    for L in (50, 100, 200):
        ex = coaxial.excess_at(L, 1.0, 1.0, 2.0) / unit
        err[L] = (0.5 + ex[0] - ex[2] - (1.5 * z3 - 1), 0.5 + ex[0] + ex[2] - (9 / 8 * z3 - 1))
    for lo, hi in ((50, 100), (100, 200)):
        assert 3.3 < err[lo][0] / err[hi][0] < 4.3
    assert abs(err[100][1]) < 1e-13


def test_adaptive_solver_meets_its_tolerance() -> None:
    """pair_excess and added_mass stop at L where the next degrees change nothing beyond tol."""
    for d in (2.02, 2.5):
        p = exact.pair_excess(1.0, 1.0, d, tol=1e-8)
        ref = exact.pair_excess(1.0, 1.0, d, tol=1e-13).values()
        scale = coaxial._scales(1.0, 1.0, d)
        assert np.max(np.abs(p.values() - ref) / scale) < 1e-8


@pytest.mark.parametrize(
    "centres",
    [
        [[0.0, 0, 0], [2.5, 0, 0], [5.0, 0, 0]],  # collinear
        [[0.0, 0, 0], [2.5, 0, 0], [1.25, 2.5 * math.sqrt(0.75), 0]],  # triangle
        [[0.0, 0, 0], [2.5, 0, 0], [0.0, 2.5, 0]],  # L-shape
    ],
    ids=["collinear", "triangle", "L-shape"],
)
def test_three_spheres_meet_the_issue_tolerance(centres) -> None:
    """Issue 11: three spheres at spacing 2.5 radii, the full 9 x 9 A to 1e-6 of its largest
    entry (against a solve 12 degrees higher)."""
    centres = np.array(centres)
    sol = exact.added_mass(centres, np.ones(3), rho=RHO, tol=1e-6)
    ref = exact.added_mass_at(centres, np.ones(3), sol.L + 12, rho=RHO)
    assert np.abs(sol.A - ref).max() < 1e-6 * np.abs(ref).max()


@pytest.mark.slow
@pytest.mark.parametrize("q", [1.0, 0.5])
def test_contact_extrapolation_is_stable_in_L(q: float) -> None:
    """Convergence study at contact: extrapolations from L <= 400 and L <= 800 agree to 5e-8
    of every entry (the closed forms check 1e-9 for equal spheres, moving along the line)."""
    lo = exact.contact_excess(1.0, q, L_max=400).values()
    hi = exact.contact_excess(1.0, q, L_max=800).values()
    assert np.max(np.abs(lo / hi - 1)) < 5e-8


# --- many bodies ----------------------------------------------------------------------------------


def test_three_sphere_screening() -> None:
    """Three equal spheres on a line, spacing 2.5 radii: the coupling of the outer two is about
    30 % smaller in magnitude than the pairwise value (-0.012 rho V): the middle one screens."""
    R = 1.0
    unit = _volume(R)
    centres = np.array([[0.0, 0, 0], [2.5, 0, 0], [5.0, 0, 0]])
    A = exact.added_mass(centres, np.full(3, R), tol=1e-9).A / unit
    pair = exact.pair_excess(R, R, 5.0).C_x / unit
    assert abs(pair + 0.012) < 2e-6
    screening = 1 - A[0, 6] / pair
    assert 0.25 < screening < 0.35


def test_gradient_matches_finite_differences_of_the_energy() -> None:
    """dA/dP from the differentiated linear system: the force -dT/dP = -1/2 V.dA/dP V agrees
    with central differences of T; the fluid exerts no net force on the group (translation)."""
    rng = np.random.default_rng(2)
    centres, radii = _general_position(rng, 3)
    L = 8
    A, dA = multipole.added_mass_gradient(centres, radii, L, rho=RHO)
    V = rng.normal(size=9)
    h = 1e-5
    for p in range(9):
        plus, minus = centres.ravel().copy(), centres.ravel().copy()
        plus[p] += h
        minus[p] -= h
        Tp = 0.5 * V @ multipole.added_mass_at(plus.reshape(3, 3), radii, L, rho=RHO) @ V
        Tm = 0.5 * V @ multipole.added_mass_at(minus.reshape(3, 3), radii, L, rho=RHO) @ V
        assert abs((Tp - Tm) / (2 * h) - 0.5 * V @ dA[p] @ V) < 1e-8 * (V @ A @ V)
    for c in range(3):
        assert np.abs(dA[c::3].sum(axis=0)).max() < 1e-13 * np.abs(dA).max()


# --- the tabulated interpolant ----------------------------------------------------------------


@pytest.fixture(scope="module", params=[0.5, 1.0 / 3.0], ids=["equal", "ratio_half"])
def pair_table(request) -> table.PairTable:
    return table.table_for(round(request.param, 12))  # shared with exact_pair_blocks


def _six(v) -> np.ndarray:
    """(alpha_i, alpha_j, C_x, beta_i, beta_j, C_y) from pair_blocks-form numbers."""
    return np.array([v[0] + v[3], v[1] + v[4], v[2] + v[5], v[0], v[1], v[2]])


def test_interpolant_matches_direct_solves(pair_table: table.PairTable) -> None:
    """1e-6 relative for d/(R_i + R_j) >= 1.01 (issue 11), 1e-5 at 1.0002, the contact
    values held inside contact; derivatives against central differences of direct solves."""
    a = pair_table.a
    rng = np.random.default_rng(1)
    s_far = np.concatenate([[1.01, 1.0101, 2.0, 4e3], 1 + np.exp(rng.uniform(-4.6, 5.0, 12))])
    for s, tol in [(s, 1e-6) for s in s_far] + [(1.0002, 1e-5)]:
        direct = coaxial.pair_excess(a, 1 - a, s, rho=RHO, tol=1e-9).values()
        got = _six(table.evaluate(*pair_table.arrays(), RHO, a, 1 - a, s))
        assert np.max(np.abs(got / direct - 1)) < tol, s
    for s in (1.02, 1.3, 3.0):
        h = 1e-4 * (s - 1)
        slope = (
            coaxial.pair_excess(a, 1 - a, s + h, rho=RHO, tol=1e-13).values()
            - coaxial.pair_excess(a, 1 - a, s - h, rho=RHO, tol=1e-13).values()
        ) / (2 * h)
        v = table.evaluate(*pair_table.arrays(), RHO, a, 1 - a, s)
        got = _six(v[6:])
        assert np.max(np.abs(got - slope) / np.abs(slope)) < 1e-5, s
    contact = coaxial.converged_contact_excess(a, 1 - a, rho=RHO).values()
    for s in (1.0, 0.97):
        v = table.evaluate(*pair_table.arrays(), RHO, a, 1 - a, s)
        np.testing.assert_allclose(_six(v), contact, rtol=1e-9)
        assert not any(v[6:])


def test_exact_pair_blocks_in_pair_blocks_form() -> None:
    """Scaled radii and density scale the table; far apart it is Lamb's variant of pair_blocks
    (the kernel's own convention: beyond the isolated added masses), value and derivative."""
    Ri, Rj = 2.0, 1.0
    d = 200.0  # Lamb's next self terms are ~ 4 R^2/d^2 = 4e-4 relative here
    v = np.array(exact.exact_pair_blocks(RHO, Ri, Rj, d))
    w = np.array(coefficients.pair_blocks(RHO, Ri, Rj, d, coefficients.LAMB))
    np.testing.assert_allclose(v, w, rtol=1e-3)
    direct = coaxial.pair_excess(Ri, Rj, 3.3, rho=RHO, tol=1e-11).values()
    got = _six(exact.exact_pair_blocks(RHO, Ri, Rj, 3.3))
    np.testing.assert_allclose(got, direct, rtol=1e-6)


def test_evaluate_compiles_with_numba() -> None:
    """The interpolant is plain floats and arrays: numba compiles it unchanged."""
    numba = pytest.importorskip("numba")
    t = table.table_for(0.5)
    compiled = numba.njit(cache=False)(table.evaluate)
    for d in (1.5, 2.0, 2.0005, 2.05, 3.0, 1e6):
        assert compiled(*t.arrays(), RHO, 1.0, 1.0, d) == pytest.approx(
            table.evaluate(*t.arrays(), RHO, 1.0, 1.0, d), rel=1e-14, abs=1e-300
        )


def test_bad_input_names_the_spheres() -> None:
    with pytest.raises(ValueError, match="spheres 0 and 1"):
        exact.added_mass(np.array([[0.0, 0, 0], [1.5, 0, 0]]), np.ones(2))
    with pytest.raises(ValueError, match="sphere 1: radius"):
        exact.added_mass(np.array([[0.0, 0, 0], [5.0, 0, 0]]), np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="contact_excess"):
        exact.pair_excess(1.0, 1.0, 2.0)


@pytest.mark.parametrize(("radius", "centre", "message"), [
    (np.inf, 3.0, "sphere 1: radius inf is not a positive finite number"),
    (1.0, np.nan, "centres must be finite"),
])  # fmt: skip
def test_the_dense_solver_refuses_an_infinite_radius_and_nan_centres(radius, centre,
                                                                     message) -> None:  # fmt: skip
    """multipole once took an infinite radius and refused NaN centres as 'touch or overlap'."""
    with pytest.raises(ValueError, match=message):
        multipole.added_mass_at(np.array([[0.0, 0, 0], [centre, 0, 0]]), np.array([1.0, radius]), 4)
