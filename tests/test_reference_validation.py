"""Physics specification of the independent reference (comparisons/reference.py): input
switches, contact and invalid use.

Each test states one property of the paper's model (see reference_helpers.py). The other
parts: test_reference_line.py (the line), test_reference_planar.py (the plane).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from reference_helpers import (
    added_mass,
    commanded,
    fig2_system,
    separation,
)

from comparisons.inputs import Hold, Sinusoid, Switched
from comparisons.reference import (
    InternalMass,
    ReferenceSystem,
    Sphere,
    initial_state,
    integrate,
    momentum,
    sphere_momenta,
)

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
