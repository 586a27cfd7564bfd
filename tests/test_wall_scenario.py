"""The sphere-near-wall scenario (issue 11, item 3): an oscillating sphere is drawn to a wall.

The scenario's metrics set MuJoCo (``paper`` and ``exact`` variants with a wall) against the
averaged slow ODE of comparisons/scenarios/wall_averaging.py. Here: every metric within its
tolerance, at the main job's horizon and at the shortest one; the drift is toward the wall,
faster for the normal drive (Lamb's 3/8 against 3/16); the averaged force is attractive at every
height; and the averaging itself, against the unaveraged equations of motion integrated
directly, has the errors that module's docstring derives (O(zeta/h) at leading order, gone in
the orbit model).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from comparisons.scenarios import SCENARIOS, wall
from comparisons.scenarios import wall_averaging as avg


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return SCENARIOS["wall"](tmp_path_factory.mktemp("wall"))


def test_every_metric_meets_its_tolerance(result) -> None:
    assert result.figure.exists()
    assert len(result.metrics) == 3 * len(wall.VARIANTS) * len(wall.CASES)
    failing = {k: (m.value, m.tolerance) for k, m in result.metrics.items() if not m.ok}
    assert not failing


def test_the_shortest_horizon_meets_the_same_tolerances(tmp_path) -> None:
    short = SCENARIOS["wall"](tmp_path, horizon=0.05)  # MIN_PERIODS periods of each drive
    assert all(len(short.data[f"exact_{c}"]["period_mean_h"]) == wall.MIN_PERIODS
               for c in wall.CASES)  # fmt: skip
    failing = {k: (m.value, m.tolerance) for k, m in short.metrics.items() if not m.ok}
    assert not failing


def test_the_sphere_is_drawn_to_the_wall_faster_by_a_normal_drive(result) -> None:
    for variant in wall.VARIANTS:
        means = {c: np.array(result.data[f"{variant}_{c}"]["period_mean_h"]) for c in wall.CASES}
        for c, h in means.items():
            assert np.all(np.diff(h) < 0), f"{variant} {c}: the mean height must fall"
            assert result.data[f"{variant}_{c}"]["drift"]["mujoco"] < 0
        n = len(means["normal"])  # the same times: the normal drive's run is the shorter
        # force ~ A_d' <v_d^2>: Lamb's 3/8 against 3/16, twice the pull at the same height
        ratio = (means["normal"][-1] - avg.H0) / (means["parallel"][n - 1] - avg.H0)
        assert ratio > 1.5


@pytest.mark.parametrize("name", ["paper", "exact"])
def test_the_averaged_force_attracts_at_every_height(name: str) -> None:
    inertia = avg.paper_inertia() if name == "paper" else avg.exact_inertia()
    for h in np.linspace(1.45, 2.7, 6):
        forces = {
            (c, orbit): avg.mean_force(inertia, c, float(h), avg.AMPLITUDE, orbit)
            for c in wall.CASES
            for orbit in (False, True)
        }
        assert all(f < 0 for f in forces.values()), (h, forces)
    far = {c: avg.mean_force(inertia, c, 2.7, avg.AMPLITUDE, False) for c in wall.CASES}
    assert far["normal"] / far["parallel"] == pytest.approx(2.0, rel=0.05)


def unaveraged_height(case: str, a: float, t: np.ndarray) -> np.ndarray:
    """The sphere's height from its equations of motion, fast oscillation and all
    (wall_averaging.py's Lagrangian, the paper's wall inertia, xi = a sin(w t) prescribed, zero
    momentum at t = 0): normal drive, state (h, P) with P = M_perp h' + mu xi', P' = 1/2 A_perp'
    h'^2; parallel drive, x' = -mu xi' / M_par(h), state (h, p = M_perp h'), p' = 1/2 A_par'
    x'^2 + 1/2 A_perp' h'^2."""
    inertia = avg.paper_inertia()
    w, m = avg.DRIVE, avg.SHELL + avg.MU

    def rhs(time: float, y: np.ndarray) -> list[float]:
        h, p = y
        (A_par, A_perp), (dA_par, dA_perp) = inertia.masses(h), inertia.slopes(h)
        q = avg.MU * a * w * math.cos(w * time)
        if case == "normal":
            v = (p - q) / (m + A_perp)
            return [v, 0.5 * dA_perp * v * v]
        v, u = p / (m + A_perp), -q / (m + A_par)
        return [v, 0.5 * dA_par * u * u + 0.5 * dA_perp * v * v]

    sol = solve_ivp(rhs, (0.0, t[-1]), [avg.H0, 0.0], t_eval=t, method="DOP853",
                    rtol=1e-11, atol=1e-13)  # fmt: skip
    return sol.y[0]


def drift(h: np.ndarray) -> float:
    return float(wall.period_means(h)[-1] - avg.H0)


@pytest.mark.parametrize("case", ["normal", "parallel"])
def test_the_averaging_has_the_errors_its_derivation_states(case: str) -> None:
    """Leading order: within LEADING_TOLERANCE, its error O(zeta/h) (the initial state) plus
    O((zeta/h)^2) (the force), so halving the stroke cuts it by 2 to 4 for the normal drive;
    the orbit model within ORBIT_TOLERANCE at both strokes."""
    periods = wall.CASES[case][2]
    t = np.arange(periods * wall.SAMPLES_PER_PERIOD + 1) * wall.PERIOD / wall.SAMPLES_PER_PERIOD
    inertia = avg.paper_inertia()
    errors = {}
    for a in (avg.AMPLITUDE, avg.AMPLITUDE / 2):
        direct = drift(unaveraged_height(case, a, t))
        assert direct < 0
        leading = drift(avg.averaged_height(inertia, case, t, a))
        orbit = drift(avg.averaged_height(inertia, case, t, a, orbit=True))
        errors[a] = abs(direct - leading) / abs(leading)
        assert errors[a] <= wall.LEADING_TOLERANCE[case]
        assert abs(direct - orbit) / abs(orbit) <= wall.ORBIT_TOLERANCE
    if case == "normal":
        assert 2.0 < errors[avg.AMPLITUDE] / errors[avg.AMPLITUDE / 2] < 4.0
