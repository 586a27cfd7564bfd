"""Physics specification of the independent reference (comparisons/reference.py): motion along
the line of centres.

Each test states one property of the paper's model (see reference_helpers.py). The other
parts: test_reference_planar.py (the plane), test_reference_validation.py (switches,
contact, invalid use).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from reference_helpers import (
    FIG10_P0,
    PHASE_FIG2,
    added_mass,
    commanded,
    compliant_period,
    compliant_system,
    fig2_system,
    fig10_system,
    mirrored,
    negated,
    period_mean,
    separation,
)
from scipy.integrate import solve_ivp

from comparisons.inputs import Sinusoid
from comparisons.reference import (
    ReferenceSystem,
    Sphere,
    energy,
    initial_state,
    integrate,
    momentum,
    sphere_momenta,
)


@pytest.fixture(scope="module")
def fig2_run():
    """The Fig. 2 run to t = 100 (it ends at contact), sampled every 0.05, and its wall time."""
    start = time.perf_counter()
    sol = integrate(fig2_system(), np.linspace(0.0, 100.0, 2001))
    return sol, time.perf_counter() - start


# --------------------------------------------------------------------------------------------
# Sec. II.B, Fig. 2: out-of-phase internal masses attract the spheres (Eq. 4)
# --------------------------------------------------------------------------------------------


def test_fig2_out_of_phase_masses_attract_until_contact(fig2_run):
    sol, wall = fig2_run
    d = separation(sol)
    # [x1' x2'] < 0 for a phase offset of 11 pi/12 > pi/2, so Eq. 4 is attractive.
    assert sol.contact_time is not None and 60.0 < sol.contact_time < 100.0
    # Contact is at t = 78.47 with the zero-momentum start; the paper's spheres "nearly
    # collide around t = 90". Well before contact the gap has already closed by a third.
    assert d[np.searchsorted(sol.t, 75.0)] < 5.5
    assert period_mean(sol, d, 60.0, 2 * math.pi) < 6.5
    # Samples stop before contact and the spheres never interpenetrate.
    assert sol.t[-1] < sol.contact_time and np.all(d > 4.0)
    assert wall < 10.0  # ~0.1 s once lambdified (the symbolic derivation adds ~0.3 s)


def test_fig2_drift_follows_the_averaged_force_of_eq4(fig2_run):
    """The slow approach matches d'' = 2 F_x / (M + mu) with F_x of Eq. 4 and the Eq. 6 velocities.

    The oscillation is centred on x_i(0) + a xi_i(0) (a = mu/(mu + M)), so the averaged model
    starts from that mean separation at rest.
    """
    sol, _ = fig2_run
    big = added_mass(1.0, 2.0)
    a = 5.0 / (5.0 + big)
    mean_x1x2 = 0.5 * a * a * math.cos(PHASE_FIG2)  # [x1' x2'] from Eq. 6
    d0 = 8.0 + a * (math.cos(PHASE_FIG2) - 1.0)

    def averaged(_t, y):
        force = 6.0 * math.pi * 2.0**6 / y[0] ** 4 * mean_x1x2  # Eq. 4 (negative: attraction)
        return [y[1], 2.0 * force / (big + 5.0)]

    checkpoints = [20.0, 40.0]
    approx = solve_ivp(averaged, (0.0, 40.0), [d0, 0.0], t_eval=checkpoints, rtol=1e-10).y[0]
    d = separation(sol)
    for t_c, d_avg in zip(checkpoints, approx, strict=False):
        d_full = period_mean(sol, d, t_c, 2 * math.pi)
        # measured: 7.403 vs 7.371 at t = 20, 6.890 vs 6.802 at t = 40
        assert d_full < d0 - 0.1
        assert abs((d0 - d_full) - (d0 - d_avg)) < 0.2 * (d0 - d_avg)


# --------------------------------------------------------------------------------------------
# Noether: L depends on the positions only through p2 - p1, so sum_i dL/dp_i' is conserved
# --------------------------------------------------------------------------------------------


def test_total_momentum_conserved_on_the_line(fig2_run):
    sol, _ = fig2_run
    keep = sol.t <= 60.0
    P = momentum(fig2_system(), sol)[keep]
    assert P.shape == (keep.sum(), 1)
    assert np.max(np.abs(P - P[0])) < 1e-9  # measured 4.1e-10
    assert abs(P[0, 0]) < 1e-12  # zero-momentum start


def test_initial_state_gives_each_sphere_zero_momentum():
    for system, p0 in [
        (fig2_system(), None),
        (fig10_system(), FIG10_P0),
        (compliant_system(), None),
    ]:
        state = initial_state(system, p0, t0=0.3)
        assert np.max(np.abs(sphere_momenta(system, 0.3, state))) < 1e-13


# --------------------------------------------------------------------------------------------
# Energy: conserved with the commanded mass held (Eq. 7), dissipated by the damper
# --------------------------------------------------------------------------------------------


def test_energy_conserved_with_compliant_mass():
    system = compliant_system()
    period = compliant_period(system)
    state0 = initial_state(system, compliant_s0=(0.0, 0.5))
    sol = integrate(system, np.linspace(0.0, 100 * period, 10001), state0=state0)
    assert sol.contact_time is None
    E = energy(system, sol)
    assert E[0] == pytest.approx(0.5 * 45.0 * 0.5**2, rel=1e-14)  # all in the spring at t = 0
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-8  # measured 2.2e-9
    # the compliant mass keeps oscillating with nearly its full amplitude
    assert np.max(np.abs(sol.s[-200:, 1])) > 0.45


def test_damping_dissipates_energy_monotonically_at_rate_c_s_dot_squared():
    c = 0.2
    system = compliant_system(c)
    period = compliant_period(system)
    state0 = initial_state(system, compliant_s0=(0.0, 0.5))
    sol = integrate(system, np.linspace(0.0, 20 * period, 8001), state0=state0)
    E = energy(system, sol)
    assert np.all(np.diff(E) <= 1e-12 * E[0])
    assert E[-1] < 0.5 * E[0]
    # dE/dt = -c s'^2 (Rayleigh dissipation): the integrated loss matches.
    power = c * sol.s_dot[:, 1] ** 2
    lost = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(sol.t))])
    assert np.max(np.abs((E[0] - E) - lost)) < 1e-5 * E[0]


# --------------------------------------------------------------------------------------------
# Far field: the isolated mechanical connection of Eq. 6
# --------------------------------------------------------------------------------------------


def test_far_apart_spheres_follow_the_isolated_mechanical_connection():
    rho = 1.3
    spheres = (
        Sphere(R=2.0, m=1.5, mass=commanded(5.0, Sinusoid(amplitude=0.8, omega=1.0))),
        Sphere(R=1.2, m=0.5, mass=commanded(3.0, Sinusoid(amplitude=1.1, omega=2.3, phase=0.4))),
    )
    system = ReferenceSystem(rho=rho, spheres=spheres, planar=False)
    sol = integrate(system, np.linspace(0.0, 20.0, 1001), p0=(-1000.0, 1000.0))
    for i, sph in enumerate(spheres):
        gain = sph.mass.mu / (sph.mass.mu + sph.m + added_mass(rho, sph.R))
        expected = -gain * sol.s_dot[:, i]
        scale = np.max(np.abs(expected))
        assert np.max(np.abs(sol.v[:, i, 0] - expected)) < 1e-6 * scale


# --------------------------------------------------------------------------------------------
# Symmetries
# --------------------------------------------------------------------------------------------


def test_mirror_symmetry_on_the_line():
    s1 = Sphere(R=2.0, m=0.5, mass=commanded(5.0, Sinusoid(amplitude=1.0, omega=1.3)))
    s2 = Sphere(R=1.4, m=1.0, mass=commanded(3.0, Sinusoid(amplitude=0.7, omega=0.9, phase=2.0)))
    system = ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=False)
    t = np.linspace(0.0, 30.0, 601)
    sol = integrate(system, t, p0=(-3.0, 5.0))
    mir = integrate(mirrored(system), t, p0=(-5.0, 3.0))
    assert np.max(np.abs(mir.p[:, ::-1, 0] + sol.p[:, :, 0])) < 1e-10
    assert np.max(np.abs(mir.v[:, ::-1, 0] + sol.v[:, :, 0])) < 1e-10
    # Without relabelling, sphere 1 sits to the right of sphere 2 (d = |x2 - x1|).
    right_left = integrate(negated(system), t, p0=(3.0, -5.0))
    assert np.max(np.abs(right_left.p[:, :, 0] + sol.p[:, :, 0])) < 1e-10


# --------------------------------------------------------------------------------------------
# The "lamb" variant only changes T_y (Eq. 9): motion across the line of centres
# --------------------------------------------------------------------------------------------


def test_lamb_variant_is_irrelevant_along_the_line_of_centres():
    t = np.linspace(0.0, 30.0, 301)
    paper = integrate(fig2_system(), t)
    lamb = integrate(fig2_system(variant="lamb"), t)
    assert np.array_equal(paper.p, lamb.p)
    on_axis = ((-4.0, 0.0), (4.0, 0.0))
    paper_2d = integrate(fig2_system(planar=True), t, p0=on_axis)
    lamb_2d = integrate(fig2_system(planar=True, variant="lamb"), t, p0=on_axis)
    assert np.max(np.abs(paper_2d.p - lamb_2d.p)) < 1e-12
