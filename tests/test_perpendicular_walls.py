"""Perpendicular walls (a floor and a side wall, a corner of three) by the method of images.

The reflections in k mutually perpendicular planes commute and generate a group of 2^k elements,
so each sphere has 2^k - 1 images and the flow of all copies is symmetric under every wall: the
fluid's energy is 2^-k of theirs, for every variant. Checked here: A against the numpy multipole
solver applied to the copies written out explicitly (x -> -x, z -> -z and both), a side wall far
away gives the one-wall fluid, forces against finite differences of the energy, energy of a
released spring run, the symmetry that exchanges the two walls; parallel walls (infinitely many
images) and oblique ones are refused naming them.
"""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest
from helpers import energy_drift

import hydro_plugin
from hydro_plugin.exact.close_pairs import reduced_added_mass
from hydro_plugin.kernel.reduction_tables import pair_degree
from hydro_plugin.state import generalized_inertia, generalized_terms
from mjcf.spring_spheres import spring_spheres_xml

RHO = 1.0
ISOLATED = 2.0 / 3.0 * math.pi * RHO  # (2/3) pi rho R^3, R = 1
#: Plane geoms: the floor z = 0 (normal +z), the side wall x = 0 (normal +x), the back wall
#: y = 0 (normal +y), a ceiling z = 6 (normal -z) and a wall tilted by 45 degrees.
PLANES = {
    "floor": 'pos="0 0 0"',
    "side": 'pos="{side} 0 0" zaxis="1 0 0"',
    "back": 'pos="0 0 0" zaxis="0 1 0"',
    "ceiling": 'pos="0 0 6" zaxis="0 0 -1"',
    "tilted": 'pos="0 0 0" zaxis="1 0 1"',
}


def cornered(centres, walls: str, variant: str = "exact", side: float = 0.0, **kwargs):
    """Unit spheres at `centres` on x, y, z sliders beside the plane geoms named in `walls`."""
    xml = spring_spheres_xml(centres, variant, kwargs.pop("tolerance", 1e-8), rho=RHO, **kwargs)
    xml = xml.replace(
        '<config key="tolerance"', f'<config key="walls" value="{walls}"/><config key="tolerance"'
    )
    planes = "".join(
        f'<geom name="{name}" type="plane" size="20 20 1" contype="0" conaffinity="0" '
        f"{where.format(side=side)}/>"
        for name, where in PLANES.items()
    )
    return mujoco.MjModel.from_xml_string(xml.replace("<worldbody>", f"<worldbody>{planes}"))


def fluid_block(m: mujoco.MjModel, d: mujoco.MjData | None = None) -> np.ndarray:
    d = mujoco.MjData(m) if d is None else d
    inertia = generalized_inertia(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return inertia - M


def copies_reference(centre: np.ndarray, axes: tuple[int, ...], L: int) -> np.ndarray:
    """2^-k sum_{a, b} R_a A2_ab R_b for one sphere and its images in the coordinate planes
    normal to `axes` through the origin (R_a = the diagonal sign flips of copy a), A2 of the
    numpy solver at degree L with every pair's high degrees reduced as the kernel reduces them
    and the pairs' converged near field (exact.close_pairs)."""
    signs = []
    for flips in itertools.product((1.0, -1.0), repeat=len(axes)):
        s = np.ones(3)
        for axis, f in zip(axes, flips, strict=True):
            s[axis] = f
        signs.append(s)
    n = len(signs)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    A2 = reduced_added_mass(np.array([centre * s for s in signs]), np.ones(n), L, pair_degree(L),
                            pairs, shared=True)  # fmt: skip
    J = np.vstack([np.diag(s) for s in signs])  # W = J V: each copy's velocity
    return J.T @ A2 @ J / len(signs)


@pytest.mark.parametrize(
    ("walls", "centre", "axes"),
    [("floor side", (1.4, 0.2, 1.3), (2, 0)), ("floor side back", (1.5, 1.6, 1.4), (2, 0, 1))],
    ids=["floor and side wall", "corner of three"],
)
def test_inertia_is_the_multipole_solution_of_the_copies(walls, centre, axes) -> None:
    """One sphere near two (four copies) or three (eight) perpendicular walls: the plugin's A is
    the numpy solver's on the explicit copies at the same L, to 1e-9."""
    m = cornered([centre], walls)
    fluid = hydro_plugin.check(m)
    assert fluid.copies == 2 ** len(axes) and fluid.manybody
    A = fluid_block(m)
    reference = copies_reference(np.array(centre), axes, fluid.degree)
    error = np.abs(A - reference).max() / np.abs(reference).max()
    print(f"{walls}: L = {fluid.degree}, error of A {error:.1e}, diag {np.diag(A) / ISOLATED}")
    assert error < 1e-9, error
    floor_only = copies_reference(np.array(centre), (2,), fluid.degree)
    assert A[0, 0] > floor_only[0, 0] * (1 + 1e-3)  # the side wall adds inertia normal to it


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_a_far_side_wall_leaves_the_one_wall_fluid(variant: str) -> None:
    """The side wall 1000 radii away (its effect ~ (R/D)^3 = 1e-9): A of two spheres is that of
    the floor alone, to 1e-8 of its largest entry; 10 radii away it is not."""
    centres = ((0.0, 0.0, 1.5), (2.6, 0.5, 2.0))
    one = fluid_block(cornered(centres, "floor", variant, tolerance=1e-10))
    for side, close in ((-1000.0, True), (-10.0, False)):
        two = fluid_block(cornered(centres, "floor side", variant, side=side, tolerance=1e-10))
        assert (np.abs(two - one).max() < 1e-8 * np.abs(one).max()) == close, side
    assert np.abs(one[:3, 3:]).max() > 1e-3 * ISOLATED  # coupled


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_generalized_force_is_the_finite_difference_force_of_the_energy(variant: str) -> None:
    """One sphere near the floor and the side wall: G_q = -(dA_q/dt) q' + dT/dq, both by
    central differences (Richardson), to 1e-8 of the largest entry."""
    m = cornered([(1.4, 0.2, 1.3)], "floor side", variant, tolerance=1e-6)
    d = mujoco.MjData(m)
    q0, qdot = np.array([0.05, 0.1, -0.05]), np.array([-0.8, 0.5, 1.1])

    def terms(q):
        d.qpos[:] = q
        d.qvel[:] = qdot
        return generalized_terms(m, d)

    def fd(f, h):
        return (4 * (f(h / 2) - f(-h / 2)) / h - (f(h) - f(-h)) / (2 * h)) / 3

    _, G = terms(q0)
    h, basis = 1e-3, np.eye(m.nv)
    dT = np.array([
        fd(lambda t, k=k: 0.5 * qdot @ terms(q0 + t * basis[k])[0] @ qdot, h) for k in range(m.nv)
    ])  # fmt: skip
    G_fd = -fd(lambda t: terms(q0 + t * qdot)[0], h) @ qdot + dT
    error = np.abs(G - G_fd).max() / np.abs(G_fd).max()
    print(f"{variant}: generalized force against finite differences {error:.1e}")
    assert error < 1e-8, error


@pytest.mark.parametrize("variant", ["paper", "exact"])
def test_released_spring_run_in_a_corner_conserves_energy(variant: str) -> None:
    """Two spheres on springs near the floor and the side wall, released at rest (RK4,
    h = 2e-3, 200 steps): the total energy stays constant to 1e-9 of itself."""
    m = cornered(((1.5, 0.0, 1.5), (1.6, 2.6, 1.7)), "floor side", variant, tolerance=1e-4,
                 stiffness=30.0, integrator="RK4", timestep=2e-3)  # fmt: skip
    d = mujoco.MjData(m)
    d.qpos[:] = [-0.2, 0.1, -0.25, 0.15, -0.2, -0.3]
    drift = energy_drift(m, d)
    print(f"{variant}: energy drift / E0 {drift:.1e}")
    assert drift < 1e-9


def test_exchanging_the_walls_is_a_symmetry() -> None:
    """A sphere as far from the floor as from the side wall: the reflection x <-> z maps the
    corner onto itself, so A_xx = A_zz; the order the walls are listed in
    does not matter."""
    A = fluid_block(cornered([(1.4, 0.3, 1.4)], "floor side"))
    B = fluid_block(cornered([(1.4, 0.3, 1.4)], "side floor"))
    assert np.abs(A - B).max() < 1e-12 * np.abs(A).max()
    assert A[0, 0] == pytest.approx(A[2, 2], rel=1e-11)
    assert abs(A[0, 2]) > 1e-4 * A[0, 0]  # the corner couples the two normal motions


@pytest.mark.parametrize(
    ("walls", "message"),
    [
        ("floor ceiling", "walls 'floor' and 'ceiling' .* are parallel: .*infinite series"),
        ("floor tilted", "walls 'floor' and 'tilted' .* meet at 45 degrees"),
        ("floor floor", "lists wall geom 'floor' twice"),
    ],
)
@pytest.mark.filterwarnings("ignore:fluid plugin")
def test_parallel_and_oblique_walls_are_refused_by_name(walls: str, message: str) -> None:
    for variant in ("paper", "exact"):
        with pytest.raises(ValueError, match=message):
            cornered([(1.5, 0.0, 1.5)], walls, variant)
