"""Variant ``exact`` beside a plane wall with two or more spheres (issue 11, item 2).

By the method of images the fluid of n spheres above a wall is half the flow of 2n spheres: each
sphere and its mirror image, moving mirror-wise. The plugin solves those 2n spheres with the
many-body multipole kernel at a degree L chosen at qpos0 and folds A and g back. Checked as
physics: A against the independent numpy multipole solver applied to the explicitly doubled
system (written out here: z -> -z, W = (V, R V), T = 1/4 W.A2 W); the one-sphere limit (the
second sphere far away) against the one-sphere ``exact`` wall and Lamb's series
C_perp = 1/2 (1 + (3/8)(a/h)^3 + ...), C_par = 1/2 (1 + (3/16)(a/h)^3 + ...) (rho V units);
forces against finite differences of the energy; energy conservation in a released spring run
in MuJoCo; MuJoCo's accelerations against the Python API's inertia; mirror symmetries.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import assert_coupled_acceleration, energy_drift

import hydro_plugin
from hydro_plugin.exact.close_pairs import reduced_added_mass
from hydro_plugin.kernel.reduction_tables import pair_degree
from hydro_plugin.state import generalized_inertia, generalized_terms
from mjcf.spring_spheres import spring_spheres_xml

RHO = 1.0
#: Two unit spheres above the floor z = 0: centre heights 1.6 and 2.0, 2.6 apart along x.
PAIR = ((0.0, 0.0, 1.6), (2.6, 0.3, 2.0))
ISOLATED = 2.0 / 3.0 * math.pi * RHO  # (2/3) pi rho R^3, R = 1


def walled_xml(centres, tolerance: float, variant: str = "exact", **kwargs) -> str:
    """Unit spheres at `centres` on x, y, z sliders (springs of `stiffness`) above the plane
    geom "floor" (z = 0, normal +z), declared as the fluid's wall."""
    xml = spring_spheres_xml(centres, variant, tolerance, rho=RHO, **kwargs)
    xml = xml.replace(
        '<config key="tolerance"', '<config key="walls" value="floor"/><config key="tolerance"'
    )
    return xml.replace(
        "<worldbody>",
        '<worldbody><geom name="floor" type="plane" size="20 20 1" contype="0" conaffinity="0"/>',
    )


def walled(centres, tolerance: float, variant: str = "exact", **kwargs) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(walled_xml(centres, tolerance, variant, **kwargs))


def fluid_block(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """generalized_inertia less MuJoCo's M: the fluid's A on the x, y, z sliders of each sphere."""
    inertia = generalized_inertia(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return inertia - M


def doubled_reference(centres: np.ndarray, L: int) -> np.ndarray:
    """1/2 Jm^T A2 Jm: A2 of the spheres and their images in z = 0 (the numpy solver at degree
    L with every pair's high degrees reduced as the kernel reduces them and the pairs'
    converged near field, exact.close_pairs), Jm = (I; R), R = diag(1, 1, -1) per sphere."""
    n = len(centres)
    images = centres * np.array([1.0, 1.0, -1.0])
    pairs = [(i, j) for i in range(2 * n) for j in range(i + 1, 2 * n)]
    A2 = reduced_added_mass(np.vstack([centres, images]), np.ones(2 * n), L, pair_degree(L),
                            pairs, RHO, shared=True)  # fmt: skip
    Jm = np.vstack([np.eye(3 * n), np.kron(np.eye(n), np.diag([1.0, 1.0, -1.0]))])
    return 0.5 * Jm.T @ A2 @ Jm


@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")  # (the test measures A)
def test_inertia_is_the_multipole_solution_of_the_doubled_system() -> None:
    """At qpos0 and at a configuration closer to the wall and to each other, the plugin's A is
    the numpy solver's on the explicit four-sphere system at the same L, to 1e-9."""
    m = walled(PAIR, 1e-8)
    fluid = hydro_plugin.check(m)
    assert fluid.manybody and fluid.degree >= 4
    d = mujoco.MjData(m)
    for qpos in (np.zeros(6), np.array([0.3, 0.1, -0.35, -0.2, 0.0, -0.5])):
        d.qpos[:] = qpos
        A = fluid_block(m, d)
        reference = doubled_reference(d.geom_xpos[fluid.geoms].copy(), fluid.degree)
        error = np.abs(A - reference).max() / np.abs(reference).max()
        print(f"L = {fluid.degree}, qpos {qpos}: error of A {error:.1e}")
        assert error < 1e-9, error
        assert A[2, 2] > A[0, 0] > ISOLATED  # the wall adds inertia, more for normal motion


def test_one_sphere_limit_is_the_one_sphere_wall() -> None:
    """The second sphere 40 radii away: sphere 0's normal and parallel added mass are the
    one-sphere exact wall's (the two-sphere table between sphere and image) to 1e-7, and at
    h = 8 they follow Lamb's series 1/2 (1 + (3/8)(a/h)^3) and 1/2 (1 + (3/16)(a/h)^3)."""
    for h in (1.3, 8.0):
        far = walled(((0.0, 0.0, h), (40.0, 0.0, h)), 1e-10)
        one = walled(((0.0, 0.0, h),), 1e-10)
        assert hydro_plugin.check(far).manybody and not hydro_plugin.check(one).manybody
        A_far = fluid_block(far, mujoco.MjData(far))[:3, :3]
        A_one = fluid_block(one, mujoco.MjData(one))
        ratio = A_far[2, 2] / ISOLATED, A_one[2, 2] / ISOLATED
        print(f"h = {h}: normal added mass {ratio[0]:.9f}, one sphere {ratio[1]:.9f}")
        np.testing.assert_allclose(A_far, A_one, rtol=0, atol=1e-7 * A_one[2, 2])
        if h == 8.0:
            x = (1.0 / h) ** 3
            assert A_far[2, 2] / ISOLATED - 1 == pytest.approx(3 / 8 * x, rel=2 * x)
            assert A_far[0, 0] / ISOLATED - 1 == pytest.approx(3 / 16 * x, rel=2 * x)


def test_generalized_force_is_the_finite_difference_force_of_the_energy() -> None:
    """G_q = -(dA_q/dt) q' + dT/dq (sliders: q'' = 0 and J constant), with dT/dq by central
    differences of T(q) = 1/2 q'.A_q(q) q' and (dA_q/dt) q' by central differences of A_q along
    q + t q' (Richardson, steps h and h/2), to 1e-8 of the largest entry."""
    m = walled(PAIR, 1e-6)
    d = mujoco.MjData(m)
    q0 = np.array([0.1, -0.05, -0.2, -0.1, 0.05, -0.3])
    qdot = np.array([0.7, -0.4, -1.1, 0.3, 0.9, 0.5])

    def terms(q):
        d.qpos[:] = q
        d.qvel[:] = qdot
        return generalized_terms(m, d)

    _, G = terms(q0)

    def fd(f, h):
        d1 = (f(h) - f(-h)) / (2 * h)
        d2 = (f(h / 2) - f(-h / 2)) / h
        return (4 * d2 - d1) / 3

    h = 1e-3
    basis = np.eye(m.nv)
    dT = np.array([
        fd(lambda t, k=k: 0.5 * qdot @ terms(q0 + t * basis[k])[0] @ qdot, h) for k in range(m.nv)
    ])  # fmt: skip
    dA_dt = fd(lambda t: terms(q0 + t * qdot)[0], h)
    G_fd = -dA_dt @ qdot + dT
    error = np.abs(G - G_fd).max() / np.abs(G_fd).max()
    print(f"generalized force against finite differences: {error:.1e}")
    assert error < 1e-8, error
    assert abs(dT[2] + dT[5]) > 1e-3 * np.abs(dT).max()  # the wall breaks translation along z
    assert abs(dT[0] + dT[3]) < 1e-9 * np.abs(dT).max()  # but not along it


def test_each_evaluation_is_the_exact_coupled_acceleration() -> None:
    """MuJoCo's acceleration after mj_forward solves (M + A_q) q'' = f + G_q with the A_q, G_q
    of the Python API: the plugin runs the same walled many-body solve."""
    m = walled(PAIR, 1e-6, stiffness=3.0, integrator="RK4", timestep=2e-3)
    assert_coupled_acceleration(m, mujoco.MjData(m), seed=3)


@pytest.mark.filterwarnings("ignore:fluid spheres .* closer than at qpos0")  # (the test measures A)
def test_released_spring_run_conserves_energy() -> None:
    """Two spheres on springs beside the wall, released at rest: the total energy of bodies,
    fluid and springs stays constant (RK4, h = 2e-3, 200 steps) to 1e-9 of itself, as with the
    paper's coefficients in the same run."""
    drifts = {}
    for variant in ("exact", "paper"):
        m = walled(PAIR, 1e-6, variant, stiffness=30.0, integrator="RK4", timestep=2e-3)
        d = mujoco.MjData(m)
        d.qpos[:] = [0.3, 0.1, -0.3, -0.2, 0.1, -0.4]
        drifts[variant] = energy_drift(m, d)
    print("energy drift / E0:", drifts)
    assert drifts["exact"] < 1e-9, drifts
    assert drifts["exact"] < 10 * drifts["paper"] + 1e-12, drifts


def test_mirror_symmetries() -> None:
    """A reflection x -> -x (it maps the wall onto itself) maps A to Q A Q and, with the
    velocities reflected, G to Q G; swapping the two spheres' places swaps their blocks; a
    translation along the wall changes nothing."""

    def terms(centres, qvel):
        m = walled(centres, 1e-6)
        d = mujoco.MjData(m)
        d.qvel[:] = qvel
        return generalized_terms(m, d)

    qvel = np.array([0.7, -0.4, -1.1, 0.3, 0.9, 0.5])
    A, G = terms(PAIR, qvel)
    Q = np.kron(np.eye(2), np.diag([-1.0, 1.0, 1.0]))
    reflected = [(-x, y, z) for x, y, z in PAIR]
    A_r, G_r = terms(reflected, Q @ qvel)
    scale_A, scale_G = np.abs(A).max(), np.abs(G).max()
    assert np.abs(A_r - Q @ A @ Q).max() < 1e-10 * scale_A
    assert np.abs(G_r - Q @ G).max() < 1e-10 * scale_G
    swap = np.kron(np.array([[0.0, 1.0], [1.0, 0.0]]), np.eye(3))
    A_s, G_s = terms(PAIR[::-1], swap @ qvel)
    assert np.abs(A_s - swap @ A @ swap).max() < 1e-10 * scale_A
    assert np.abs(G_s - swap @ G).max() < 1e-10 * scale_G
    A_t, G_t = terms([(x + 3.0, y - 1.0, z) for x, y, z in PAIR], qvel)
    assert np.abs(A_t - A).max() < 1e-10 * scale_A
    assert np.abs(G_t - G).max() < 1e-10 * scale_G
    assert np.abs(A[:3, 3:]).max() > 1e-3 * ISOLATED  # the spheres are coupled


@pytest.mark.filterwarnings("ignore:fluid plugin")
def test_a_sphere_reaching_the_wall_at_qpos0_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="fluid sphere 's1' is inside or behind wall 'floor'"):
        walled(((0.0, 0.0, 2.0), (3.0, 0.0, 0.9)), 1e-6)
    with pytest.raises(ValueError, match="fluid sphere 's1' reaches wall 'floor' at qpos0"):
        walled(((0.0, 0.0, 2.0), (3.0, 0.0, 1.0)), 1e-6)  # touching: exact needs it apart


@pytest.mark.parametrize(
    ("height", "message"),
    [
        (
            0.9,
            r"did not converge with fluid sphere 's0' and wall 'floor' this close; it is "
            r"passing into it \(no contact",
        ),
        (0.8, "fluid sphere 's0' passed into wall 'floor'"),
    ],
)
def test_a_sphere_pushed_into_the_wall_fails_with_a_message(height: float, message: str) -> None:
    """L is fixed at qpos0 (tolerance 1e-5, both spheres at height 1.25: L = 6); a sphere pushed
    to height 0.9 (its image 1.8 R away, within the allowed overlap) leaves the solve at that
    degree unconverged (the message names the sphere and the wall closest), and at 0.8 it has
    passed into the wall: each step says so. At 0.97 (a
    soft contact's overlap) the step runs: the pair of sphere and image keeps its table's
    contact values."""
    m = walled(((0.0, 0.0, 1.25), (2.5, 0.0, 1.25)), 1e-5)
    assert hydro_plugin.check(m).degree == 6
    d = mujoco.MjData(m)
    d.qpos[2] = 0.97 - 1.25
    d.qvel[:] = 0.1
    mujoco.mj_forward(m, d)
    assert np.all(np.isfinite(d.qacc)) and np.all(d.qfrc_fluid != 0.0)
    d.qpos[2] = height - 1.25
    with pytest.raises(mujoco.FatalError, match=message):
        mujoco.mj_forward(m, d)

