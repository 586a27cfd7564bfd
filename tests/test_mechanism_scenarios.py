"""The main job's mechanism scenarios (issue 10, items 6 (a), (b), (c), (e) and 7), run short.

Specifications: with constraints, contacts and limits solved under the fluid's inertia M + A_q,
(a) a rigid rod and (e) a joint limit move the total linear momentum (bodies plus fluid
impulse) no more than the same model without them under the same integrator; (b) an undamped
head-on collision conserves momentum to 1e-8 of |p| and leaves the spheres with the impulsive
elastic velocities of the inertia at contact (Eq. 3 at d = R1 + R2), to 1 %; (c) a spring
pendulum beside a free sphere follows the independent reference to 1e-5 with RK4's order 4.
Each test also checks that what it compares happened (the rod held, the stop was struck, the
ball was pushed), so a vacuous run cannot pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from comparisons.scenarios import collision, collision_physics, mechanisms


@pytest.fixture(scope="module")
def results(main_job) -> dict:
    """The session's main job (tests/conftest.py) at horizon 0.25. Not shorter: the limit's two
    runs are different motions whose drifts are integration errors of one size; at 2 s
    (horizon 0.1) its RK4 ratio is 1.5, from 5 s on below 1 (the scenario's note)."""
    return main_job[1]


@pytest.mark.parametrize("name", ["rod", "collision", "pendulum", "limit"])
def test_every_metric_meets_its_tolerance_and_the_figure_is_drawn(results, name) -> None:
    result = results[name]
    assert result.figure is not None and result.figure.name == f"{name}.png"
    assert result.figure.stat().st_size > 10_000
    assert result.notes
    for key, metric in result.metrics.items():
        assert metric.ok, (name, key, metric)


@pytest.mark.parametrize("integrator", mechanisms.INTEGRATORS)
def test_a_rigid_rod_moves_no_more_momentum_than_the_free_pair(results, integrator) -> None:
    data = results["rod"].data
    rod = data["momentum_drift"][f"{integrator}_rod"]
    free = data["momentum_drift"][f"{integrator}_free"]
    assert rod <= free, (rod, free)
    assert data["rod_stretch"] <= mechanisms.ROD_HOLD


def test_without_the_rod_the_pair_moves_relative_to_each_other(results) -> None:
    """The free pair is not rigid by itself: (a) compares two different motions."""
    low, high = results["rod"].data["free_distance"]
    assert high - low > 1e-2


def test_the_collision_conserves_momentum_and_is_the_elastic_impulse(results) -> None:
    data = results["collision"].data
    assert data["momentum_change"]["located"] <= collision.MOMENTUM_TOLERANCE
    v_minus = np.array(data["touch"]["v"])
    v_plus = np.array(data["separation"]["v"])
    Mc = np.array(data["contact_inertia"])
    n = collision_physics.NORMAL
    assert n @ v_minus < 0 < n @ v_plus  # they approached, and they part
    assert n @ v_plus == pytest.approx(-(n @ v_minus), rel=1e-2)  # restitution 1
    assert v_plus @ Mc @ v_plus == pytest.approx(v_minus @ Mc @ v_minus, rel=1e-4)  # undamped
    np.testing.assert_allclose(v_plus, data["separation"]["elastic"], rtol=1e-2)


def test_the_contact_inertia_is_eq_3_and_it_matters() -> None:
    """Mc at d = R1 + R2 is the paper's Eq. 3; the elastic answer with the isolated added
    masses alone (no Lamb terms) is more than 1 % away, so the 1 % comparison can fail."""
    Mc = collision_physics.contact_inertia()
    added = [2.0 / 3.0 * np.pi * R**3 for R in collision_physics.RADII]  # rho = 1
    isolated = np.diag(np.array(collision_physics.SHELLS) + added)
    assert Mc[0, 1] == Mc[1, 0] == pytest.approx(-2.0 * np.pi * 8.0 / 27.0)  # -N_x at d = 3
    assert np.all(np.diag(Mc) > np.diag(isolated))
    v = np.array([0.95, -0.74])
    with_lamb, without = collision_physics.elastic(v), collision_physics.elastic(v, isolated)
    assert np.linalg.norm(with_lamb - without) > 0.01 * np.linalg.norm(with_lamb)


def test_the_pendulum_converges_to_the_reference_at_fourth_order(results) -> None:
    errors = results["pendulum"].data["errors"]
    assert max(errors.values()) <= mechanisms.PENDULUM_TOLERANCE
    for ratio in results["pendulum"].data["ratios"]:
        assert 16.0 / 1.25 <= ratio <= 16.0 * 1.25, ratio
    assert max(results["pendulum"].data["ball_moved"]) > 1e-2  # the pendulum's flow pushes it
    assert 0 < results["pendulum"].data["closest_gap"] < 0.5  # a close pass, not a contact


@pytest.mark.parametrize("integrator", mechanisms.INTEGRATORS)
def test_a_joint_limit_moves_no_more_momentum_than_no_limit(results, integrator) -> None:
    data = results["limit"].data
    assert data["strikes"] >= 5  # the stop was struck, again and again
    limited = data["momentum_drift"][f"{integrator}_limit"]
    free = data["momentum_drift"][f"{integrator}_free"]
    assert limited <= free, (limited, free)


def test_the_stops_momentum_error_is_rk4_truncation_error(results) -> None:
    """With xi1 at rest the free mass moves slowly (its drift is round-off); the stop's fast
    motion drifts more, but by RK4's truncation error: halving h divides it by about 16."""
    rest = results["limit"].data["at_rest"]
    assert rest["free"] < rest["h/2"] < rest["h"]
    assert 16.0 / 1.25 <= rest["h"] / rest["h/2"] <= 16.0 * 1.25, rest
