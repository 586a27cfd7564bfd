"""Physics specification of the independent reference (comparisons/reference.py).

Each test states one property of the paper's model (Dear, Kelly, Choset, "Control and
Locomotion of Hydrodynamically Coupled Rigid Spheres"): the Lagrangian of Eq. 3 (line) or
Eq. 12 (plane) plus the internal masses of Eq. 5 / Eq. 15 and the spring of Eq. 7.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from comparisons.inputs import Hold, Sinusoid, Switched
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

PHASE_FIG2 = -11.0 * math.pi / 12.0


def added_mass(rho: float, R: float) -> float:
    """Isolated added mass of a sphere, (2/3) pi rho R^3 (the far-field limit of M_i - m_i)."""
    return 2.0 / 3.0 * math.pi * rho * R**3


def commanded(mu: float, inp, axis=(1.0, 0.0)) -> InternalMass:
    return InternalMass(mu=mu, axis=axis, input=inp)


def fig2_system(planar: bool = False, variant: str = "paper") -> ReferenceSystem:
    """Sec. II.B / Fig. 2: rho = 1, R = 2, m = 0, mu = 5, xi1 = cos t, xi2 = cos(t - 11 pi/12)."""
    s1 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid()))
    s2 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(phase=PHASE_FIG2)))
    return ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=planar, variant=variant)


def fig10_system(variant: str = "paper") -> ReferenceSystem:
    """Sec. III.B / Fig. 10: Fig. 2 parameters, xi1 = cos 4t, xi2 = -cos 4t along inertial x."""
    s1 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(omega=4.0)))
    s2 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid(amplitude=-1.0, omega=4.0)))
    return ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=True, variant=variant)


FIG10_P0 = ((-4.0, -4.0), (4.0, 4.0))


def compliant_system(c: float = 0.0) -> ReferenceSystem:
    """Sec. II.C: xi1 held at 0, xi2 a compliant mass (mu2 = 5, k = 45, damping c)."""
    s1 = Sphere(R=2.0, m=0.0, mass=commanded(5.0, Hold(0.0)))
    s2 = Sphere(R=2.0, m=0.0, mass=InternalMass(mu=5.0, k=45.0, c=c))
    return ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=False)


def compliant_period(system: ReferenceSystem) -> float:
    """Far-field period of the compliant mass against its free sphere (reduced mass mu M/(mu+M))."""
    sph = system.spheres[1]
    big = sph.m + added_mass(system.rho, sph.R)
    reduced = sph.mass.mu * big / (sph.mass.mu + big)
    return 2.0 * math.pi / math.sqrt(sph.mass.k / reduced)


def separation(sol: ReferenceSolution) -> np.ndarray:
    return np.linalg.norm(sol.p[:, 1, :] - sol.p[:, 0, :], axis=-1)


def period_mean(sol: ReferenceSolution, values: np.ndarray, t_centre: float, period: float):
    window = (sol.t >= t_centre - period / 2) & (sol.t < t_centre + period / 2)
    return float(np.mean(values[window]))


@pytest.fixture(scope="module")
def fig2_run():
    """The Fig. 2 run to t = 100 (it ends at contact), sampled every 0.05, and its wall time."""
    start = time.perf_counter()
    sol = integrate(fig2_system(), np.linspace(0.0, 100.0, 2001))
    return sol, time.perf_counter() - start


@pytest.fixture(scope="module")
def fig10_runs():
    t = np.linspace(0.0, 20.0, 801)
    return {v: integrate(fig10_system(v), t, p0=FIG10_P0) for v in ("paper", "lamb")}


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


def test_total_momentum_conserved_in_the_plane(fig10_runs):
    for variant, sol in fig10_runs.items():
        P = momentum(fig10_system(variant), sol)
        assert P.shape == (sol.t.size, 2)
        assert np.max(np.abs(P - P[0]), axis=0).max() < 1e-9, variant  # measured ~1e-13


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


def _negated(system: ReferenceSystem) -> ReferenceSystem:
    """x -> -x for the (x-axis, sinusoidal) inputs: every commanded displacement changes sign."""

    def flip(sph: Sphere) -> Sphere:
        inp = sph.mass.input
        neg = Sinusoid(
            amplitude=-inp.amplitude, omega=inp.omega, phase=inp.phase, offset=-inp.offset
        )
        return replace(sph, mass=replace(sph.mass, input=neg))

    return replace(system, spheres=tuple(flip(sph) for sph in system.spheres))


def _mirrored(system: ReferenceSystem) -> ReferenceSystem:
    """x -> -x and relabel 1 <-> 2: spheres swap and every input (along x) changes sign."""
    neg = _negated(system)
    return replace(neg, spheres=(neg.spheres[1], neg.spheres[0]))


def test_mirror_symmetry_on_the_line():
    s1 = Sphere(R=2.0, m=0.5, mass=commanded(5.0, Sinusoid(amplitude=1.0, omega=1.3)))
    s2 = Sphere(R=1.4, m=1.0, mass=commanded(3.0, Sinusoid(amplitude=0.7, omega=0.9, phase=2.0)))
    system = ReferenceSystem(rho=1.0, spheres=(s1, s2), planar=False)
    t = np.linspace(0.0, 30.0, 601)
    sol = integrate(system, t, p0=(-3.0, 5.0))
    mir = integrate(_mirrored(system), t, p0=(-5.0, 3.0))
    assert np.max(np.abs(mir.p[:, ::-1, 0] + sol.p[:, :, 0])) < 1e-10
    assert np.max(np.abs(mir.v[:, ::-1, 0] + sol.v[:, :, 0])) < 1e-10
    # Without relabelling, sphere 1 sits to the right of sphere 2 (d = |x2 - x1|).
    right_left = integrate(_negated(system), t, p0=(3.0, -5.0))
    assert np.max(np.abs(right_left.p[:, :, 0] + sol.p[:, :, 0])) < 1e-10


def test_mirror_symmetry_in_the_plane(fig10_runs):
    # Fig. 10 is symmetric under the point reflection p -> -p with relabelling (xi2 = -xi1).
    sol = fig10_runs["paper"]
    assert np.max(np.abs(sol.p[:, 1, :] + sol.p[:, 0, :])) < 1e-10
    # x -> -x with relabelling: sphere 1 starts at (-4, 4), sphere 2 at (4, -4).
    mir = integrate(_mirrored(fig10_system()), sol.t, p0=((-4.0, 4.0), (4.0, -4.0)))
    flip = np.array([-1.0, 1.0])
    assert np.max(np.abs(mir.p[:, ::-1, :] - sol.p * flip)) < 1e-10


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


# --------------------------------------------------------------------------------------------
# Input switches, contact, validation
# --------------------------------------------------------------------------------------------


def test_rate_jump_at_a_switch_conserves_generalized_momenta():
    # cos t -> cos(2t - pi/2) at t = pi/2: the position is continuous, the rate jumps -1 -> -2.
    inp = Switched(Sinusoid(), Sinusoid(omega=2.0, phase=-math.pi / 2), t_switch=math.pi / 2)
    system = replace(
        fig2_system(),
        spheres=(Sphere(R=2.0, m=0.0, mass=commanded(5.0, inp)), fig2_system().spheres[1]),
    )
    t_switch = math.pi / 2
    t = np.sort(np.append(np.linspace(0.0, 10.0, 1001), t_switch))
    sol = integrate(system, t)
    P = momentum(system, sol)
    assert np.max(np.abs(P - P[0])) < 1e-9
    # The same run with the first piece only, up to the switch: the left limit there.
    before = replace(
        system, spheres=(Sphere(R=2.0, m=0.0, mass=commanded(5.0, Sinusoid())), system.spheres[1])
    )
    pre = integrate(before, t[t <= t_switch])
    k = np.searchsorted(sol.t, t_switch)
    assert sol.t[k] == t_switch and np.array_equal(pre.p[:-1], sol.p[:k])

    def state(run, j):
        return np.concatenate([run.p[j].ravel(), run.v[j].ravel()])

    # Each sphere's own momentum dL/dx_i' is continuous across the jump ...
    p_left = sphere_momenta(before, t_switch, state(pre, -1))
    p_right = sphere_momenta(system, t_switch, state(sol, k))
    assert np.allclose(p_left, p_right, rtol=0.0, atol=1e-12)
    # ... so sphere 1's velocity jumps by about -a * (rate jump) = -0.23 * (-1).
    assert sol.v[k, 0, 0] - pre.v[-1, 0, 0] == pytest.approx(
        5.0 / (5.0 + added_mass(1, 2)), rel=0.05
    )


def test_contact_ends_the_run():
    s = Sphere(R=1.0, m=0.0, mass=commanded(1.0, Hold(0.0)))
    system = ReferenceSystem(rho=1.0, spheres=(s, s), planar=True)
    # sphere 2 thrown at sphere 1 along x from separation 3: contact when d = 2
    state0 = np.array([0.0, 0.0, 3.0, 0.1, 0.0, 0.0, -1.0, 0.0])
    sol = integrate(system, np.linspace(0.0, 5.0, 501), state0=state0)
    assert sol.contact_time is not None and 0.5 < sol.contact_time < 2.0
    assert sol.t[-1] <= sol.contact_time and np.all(separation(sol) > 2.0)


@dataclass(frozen=True)
class _Diverging:
    """A (non-physical) input whose acceleration becomes NaN after t = 1."""

    def value(self, t: float) -> float:
        return 0.0

    def rate(self, t: float) -> float:
        return 0.0

    def accel(self, t: float) -> float:
        return math.nan if t > 1.0 else 0.0


def _one(**mass) -> Sphere:
    return Sphere(R=1.0, m=0.0, mass=InternalMass(**mass))


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: ReferenceSystem(0.0, (_one(mu=1.0, input=Hold()),) * 2, False), "rho"),
        (lambda: ReferenceSystem(-1.0, (_one(mu=1.0, input=Hold()),) * 2, False), "rho"),
        (
            lambda: ReferenceSystem(
                1.0, (Sphere(0.0, 0.0, InternalMass(1.0, input=Hold())),) * 2, False
            ),
            "R",
        ),
        (
            lambda: ReferenceSystem(
                1.0, (Sphere(1.0, -1.0, InternalMass(1.0, input=Hold())),) * 2, False
            ),
            ".m",
        ),
        (lambda: ReferenceSystem(1.0, (_one(mu=-1.0, input=Hold()),) * 2, False), "mu"),
        (lambda: ReferenceSystem(1.0, (_one(mu=1.0, k=-1.0),) * 2, False), "k"),
        (lambda: ReferenceSystem(1.0, (_one(mu=1.0, c=-1.0),) * 2, False), ".c"),
        (lambda: ReferenceSystem(1.0, (_one(mu=1.0, input=Hold(), k=2.0),) * 2, False), "k"),
        (
            lambda: ReferenceSystem(1.0, (_one(mu=1.0, input=Hold()),) * 2, False, "milne"),
            "variant",
        ),
        (
            lambda: ReferenceSystem(1.0, (_one(mu=1.0, input=Hold(), axis=(0.0, 1.0)),) * 2, False),
            "axis",
        ),
        (
            lambda: ReferenceSystem(1.0, (_one(mu=1.0, input=Hold(), axis=(1.0, 1.0)),) * 2, True),
            "axis",
        ),
    ],
)
def test_invalid_systems_are_rejected(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_overlapping_or_bad_starts_are_rejected():
    s = Sphere(R=2.0, m=0.0, mass=commanded(1.0, Hold()))
    line = ReferenceSystem(1.0, (s, s), False)
    with pytest.raises(ValueError, match="overlap"):
        initial_state(line, (-1.0, 1.0))
    with pytest.raises(ValueError, match="overlap"):
        integrate(line, [0.0, 1.0], p0=(0.0, 4.0))  # touching: d = R1 + R2
    with pytest.raises(ValueError, match="overlap"):
        integrate(ReferenceSystem(1.0, (s, s), True), [0.0, 1.0], p0=((0, 0), (2.0, 2.0)))
    with pytest.raises(ValueError, match="p0"):
        initial_state(line, ((0.0, 0.0), (5.0, 0.0)))
    with pytest.raises(ValueError, match="rtol"):
        integrate(line, [0.0, 1.0], rtol=1e-6)
    with pytest.raises(ValueError, match="t_eval"):
        integrate(line, [1.0, 0.0])
    with pytest.raises(ValueError, match="compliant_s0"):
        initial_state(line, compliant_s0=(0.5, 0.0))


def test_non_finite_state_is_reported_with_its_time():
    bad = Sphere(R=1.0, m=0.0, mass=commanded(1.0, _Diverging()))
    ok = Sphere(R=1.0, m=0.0, mass=commanded(1.0, Hold()))
    system = ReferenceSystem(1.0, (bad, ok), False)
    with pytest.raises(ValueError, match=r"non-finite .* at t = 1\.\d+"):
        integrate(system, np.linspace(0.0, 3.0, 31))
