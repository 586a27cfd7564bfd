"""Physics specification of the independent reference (comparisons/reference.py): motion in the
plane.

Each test states one property of the paper's model (see reference_helpers.py). The other
parts: test_reference_line.py (the line), test_reference_validation.py (switches,
contact, invalid use).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_helpers import (
    FIG10_P0,
    added_mass,
    commanded,
    fig2_system,
    fig10_system,
    mirrored,
)

from comparisons.inputs import Hold, Sinusoid
from comparisons.reference import (
    InternalMass,
    ReferenceSolution,
    ReferenceSystem,
    Sphere,
    energy,
    initial_state,
    integrate,
    momentum,
    sphere_momenta,
)


@pytest.fixture(scope="module")
def fig10_runs():
    t = np.linspace(0.0, 20.0, 801)
    return {v: integrate(fig10_system(v), t, p0=FIG10_P0) for v in ("paper", "lamb")}


# --------------------------------------------------------------------------------------------
# Noether: L depends on the positions only through p2 - p1, so sum_i dL/dp_i' is conserved
# --------------------------------------------------------------------------------------------


def test_total_momentum_conserved_in_the_plane(fig10_runs):
    for variant, sol in fig10_runs.items():
        P = momentum(fig10_system(variant), sol)
        assert P.shape == (sol.t.size, 2)
        assert np.max(np.abs(P - P[0]), axis=0).max() < 1e-9, variant  # measured ~1e-13


# --------------------------------------------------------------------------------------------
# Energy: conserved with the commanded mass held (Eq. 7), dissipated by the damper
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["paper", "lamb"])
def test_energy_conserved_in_the_plane_with_an_oblique_compliant_mass(variant):
    """Full planar EL equations (Eq. 12 + generalized Eq. 15): a held mass along eta (0, 1) and
    a compliant mass on an axis 40 degrees off x, spheres off any symmetry axis."""
    oblique = (math.cos(0.7), math.sin(0.7))
    system = ReferenceSystem(
        rho=1.0,
        spheres=(
            Sphere(R=2.0, m=0.3, mass=commanded(4.0, Hold(0.2), axis=(0.0, 1.0))),
            Sphere(R=1.5, m=0.2, mass=InternalMass(mu=5.0, axis=oblique, k=30.0)),
        ),
        planar=True,
        variant=variant,
    )
    state0 = initial_state(system, ((-3.0, 1.0), (2.5, -2.0)), compliant_s0=(0.0, 0.6))
    sol = integrate(system, np.linspace(0.0, 60.0, 3001), state0=state0)
    assert sol.contact_time is None
    E = energy(system, sol)
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-8  # measured 1.3e-9
    P = momentum(system, sol)
    assert np.max(np.abs(P - P[0])) < 1e-9  # measured ~1e-13
    # the spheres really move in both directions, and the line of centres turns
    rel = sol.p[:, 1, :] - sol.p[:, 0, :]
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    assert np.ptp(sol.p[:, 1, 0]) > 0.1 and np.ptp(sol.p[:, 1, 1]) > 0.1
    assert np.ptp(theta) > 1e-2


# --------------------------------------------------------------------------------------------
# Consistency between the line and planar models
# --------------------------------------------------------------------------------------------


def test_planar_model_on_the_line_of_centres_reduces_to_the_line_model():
    t = np.linspace(0.0, 40.0, 801)
    line = integrate(fig2_system(planar=False), t, rtol=1e-12, atol=1e-14)
    plane = integrate(
        fig2_system(planar=True), t, p0=((-4.0, 0.0), (4.0, 0.0)), rtol=1e-12, atol=1e-14
    )
    assert np.max(np.abs(plane.p[:, :, 0] - line.p[:, :, 0])) < 1e-9  # measured 8e-12
    assert np.max(np.abs(plane.v[:, :, 0] - line.v[:, :, 0])) < 1e-9
    assert np.max(np.abs(plane.p[:, :, 1])) < 1e-14
    assert np.max(np.abs(plane.v[:, :, 1])) < 1e-14


def test_eq15_internal_mass_energy_equals_the_inertial_form():
    """Energy and momenta at an arbitrary planar state, recomputed by hand from Eqs. 3, 9, 11, 12.

    The internal masses (axis at 30 and 110 degrees) contribute 1/2 mu |p' + s' u|^2, i.e.
    Eq. 15 written in the inertial frame.
    """
    rho, R1, R2, m1, m2, mu1, mu2 = 1.1, 2.0, 1.5, 0.7, 0.3, 5.0, 4.0
    u1 = (math.cos(math.radians(30)), math.sin(math.radians(30)))
    u2 = (math.cos(math.radians(110)), math.sin(math.radians(110)))
    in1 = Sinusoid(amplitude=0.6, omega=1.7, phase=0.2)
    in2 = Sinusoid(amplitude=0.9, omega=0.8, phase=-1.0)
    system = ReferenceSystem(
        rho=rho,
        spheres=(
            Sphere(R=R1, m=m1, mass=commanded(mu1, in1, u1)),
            Sphere(R=R2, m=m2, mass=commanded(mu2, in2, u2)),
        ),
        planar=True,
    )
    t = 0.9
    p = np.array([[-2.1, 0.4], [3.0, 2.7]])
    v = np.array([[0.3, -0.2], [-0.1, 0.5]])

    def lagrangian(vel: np.ndarray) -> float:
        diff = p[1] - p[0]
        d = math.hypot(*diff)
        th = math.atan2(diff[1], diff[0])
        rot = np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])
        vb = vel @ rot.T  # Eq. 11
        r6 = R1**3 * R2**3
        M = [
            m1 + added_mass(rho, R1) * (1 + 3 * r6 / d**6),
            m2 + added_mass(rho, R2) * (1 + 3 * r6 / d**6),
        ]
        Nx = 2 * math.pi * rho * r6 / d**3
        Tx = 0.5 * M[0] * vb[0, 0] ** 2 - Nx * vb[0, 0] * vb[1, 0] + 0.5 * M[1] * vb[1, 0] ** 2
        Ty = 0.5 * M[0] * vb[0, 1] ** 2 + Nx / 2 * vb[0, 1] * vb[1, 1] + 0.5 * M[1] * vb[1, 1] ** 2
        T_mu = sum(
            0.5 * mu * np.sum((vel[i] + inp.rate(t) * np.array(u)) ** 2)
            for i, (mu, inp, u) in enumerate([(mu1, in1, u1), (mu2, in2, u2)])
        )
        return Tx + Ty + T_mu  # Eq. 12 + Eq. 15

    sol = ReferenceSolution(
        t=np.array([t]),
        p=p[None],
        v=v[None],
        s=np.array([[in1.value(t), in2.value(t)]]),
        s_dot=np.array([[in1.rate(t), in2.rate(t)]]),
        contact_time=None,
    )
    assert energy(system, sol)[0] == pytest.approx(lagrangian(v), rel=1e-13)
    state = np.concatenate([p.ravel(), v.ravel()])
    h = 1e-6
    numeric = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            dv = np.zeros((2, 2))
            dv[i, j] = h
            numeric[i, j] = (lagrangian(v + dv) - lagrangian(v - dv)) / (2 * h)
    assert np.allclose(sphere_momenta(system, t, state), numeric, rtol=1e-8, atol=1e-9)
    assert np.allclose(momentum(system, sol)[0], numeric.sum(axis=0), rtol=1e-8, atol=1e-9)


# --------------------------------------------------------------------------------------------
# Symmetries
# --------------------------------------------------------------------------------------------


def test_mirror_symmetry_in_the_plane(fig10_runs):
    # Fig. 10 is symmetric under the point reflection p -> -p with relabelling (xi2 = -xi1).
    sol = fig10_runs["paper"]
    assert np.max(np.abs(sol.p[:, 1, :] + sol.p[:, 0, :])) < 1e-10
    # x -> -x with relabelling: sphere 1 starts at (-4, 4), sphere 2 at (4, -4).
    mir = integrate(mirrored(fig10_system()), sol.t, p0=((-4.0, 4.0), (4.0, -4.0)))
    flip = np.array([-1.0, 1.0])
    assert np.max(np.abs(mir.p[:, ::-1, :] - sol.p * flip)) < 1e-10


# --------------------------------------------------------------------------------------------
# The "lamb" variant only changes T_y (Eq. 9): motion across the line of centres
# --------------------------------------------------------------------------------------------


def test_lamb_variant_changes_motion_across_the_line_of_centres(fig10_runs):
    gap = np.max(np.abs(fig10_runs["paper"].p - fig10_runs["lamb"].p))
    assert gap > 1e-4  # measured 1.4e-3 at t = 20
    # The pure perpendicular case of Sec. III.A (eta along inertial y) differs too.
    eta = (0.0, 1.0)
    spheres = (
        Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(omega=1.5), eta)),
        Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(omega=1.5, phase=0.5), eta)),
    )
    t = np.linspace(0.0, 20.0, 201)
    runs = [
        integrate(ReferenceSystem(1.0, spheres, True, v), t, p0=((-4.0, 0.0), (4.0, 0.0)))
        for v in ("paper", "lamb")
    ]
    assert np.max(np.abs(runs[0].p - runs[1].p)) > 1e-4
