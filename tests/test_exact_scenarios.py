"""The comparison layer with exact coefficients (issue 11, item 3).

Specifications:
- the reference's coefficient interface: every coefficient set's d-derivatives are those of its
  values; the numeric Euler-Lagrange path equals the symbolic (sympy) one for the paper's and
  Lamb's series, pointwise to round-off and along trajectories; with exact coefficients it
  conserves energy (held mass, compliant mass, no damper) and total momentum (Noether);
- the main job's scenarios: MuJoCo with variant "exact" follows the reference with the same
  coefficients (fig2_exact, fig10_exact); along the line of centres every converged coefficient
  exceeds the truncated one in magnitude and the spheres touch earlier; the attraction band's pole
  with the paper's coefficients is the transfer module's; the middle of three spheres screens the
  outer pair (the many-body coupling is smaller than the pairwise one), as the method of
  reflections says far apart.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from reference_helpers import FIG10_P0, commanded, fig2_system, fig10_system

from comparisons import reference, transfer
from comparisons.inputs import Hold
from comparisons.reference import coefficients as co
from comparisons.reference.derivation import compiled, params
from comparisons.scenarios import SCENARIOS
from comparisons.scenarios import exact_coefficients as ec
from mjcf import builder


def oblique_system(variant: str = "paper") -> reference.ReferenceSystem:
    """A held mass along eta, a compliant one 40 degrees off x, unequal spheres and shells."""
    oblique = (math.cos(0.7), math.sin(0.7))
    return reference.ReferenceSystem(
        rho=1.0,
        spheres=(
            reference.Sphere(R=2.0, m=0.3, mass=commanded(4.0, Hold(0.2), axis=(0.0, 1.0))),
            reference.Sphere(
                R=1.5, m=0.2, mass=reference.InternalMass(mu=5.0, axis=oblique, k=30.0)
            ),
        ),
        planar=True,
        variant=variant,
    )


# --------------------------------------------------------------------------------------------
# The coefficient interface and the numeric path
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("coefficients", [co.PAPER, co.LAMB, co.EXACT], ids=lambda c: c.name)
@pytest.mark.parametrize("radii", [(2.0, 2.0), (2.0, 1.0)])
def test_coefficient_slopes_are_the_derivatives_of_the_values(coefficients, radii) -> None:
    R1, R2 = radii
    for s in (1.02, 1.2, 2.0, 4.0):
        d = s * (R1 + R2)
        h = 1e-5 * d
        c = coefficients.at(1.3, R1, R2, d)
        fd = coefficients.at(1.3, R1, R2, d + h).value - coefficients.at(1.3, R1, R2, d - h).value
        fd /= 2 * h
        assert np.allclose(c.slope, fd, rtol=1e-5, atol=0.0), (s, c.slope, fd)
    # held at contact, with zero slope inside, as in the plugin
    inside = coefficients.at(1.3, R1, R2, 0.9 * (R1 + R2))
    touching = coefficients.at(1.3, R1, R2, R1 + R2)
    assert np.array_equal(inside.value, touching.value) and not np.any(inside.slope)


@pytest.mark.parametrize(
    "system",
    [fig2_system(), fig10_system("paper"), fig10_system("lamb"), oblique_system("lamb")],
    ids=["line", "plane-paper", "plane-lamb", "plane-oblique-compliant"],
)
def test_numeric_path_equals_the_symbolic_derivation_pointwise(system) -> None:
    numeric = replace(system, coefficients=co.coefficients_for(system.variant))
    assert system.symbolic and not numeric.symbolic
    sym, num = compiled(system), compiled(numeric)
    P = params(system)
    rng = np.random.default_rng(7)
    npos = 2 * system.dim
    for _ in range(25):
        X = rng.normal(size=npos)
        X[system.dim] += 6.0 + 4.0 * rng.random()  # sphere 2 well clear of sphere 1
        args = (list(X), *(list(rng.normal(size=n)) for n in (npos, 2, 2, 2)), P)
        (m_s, f_s), (m_n, f_n) = sym.mass_and_force(*args), num.mass_and_force(*args)
        m_s, f_s = np.array(m_s, float).ravel(), np.array(f_s, float)
        assert np.max(np.abs(m_n.ravel() - m_s)) <= 1e-13 * np.max(np.abs(m_s))
        assert np.max(np.abs(f_n - f_s)) <= 1e-12 * np.max(np.abs(f_s))
        for name in ("gen_momentum_offset", "sphere_momenta", "energy"):
            a = np.array(getattr(sym, name)(*args), float)
            b = np.array(getattr(num, name)(*args), float)
            scale = max(np.max(np.abs(a)), 1.0)
            assert np.max(np.abs(a - b)) <= 1e-13 * scale, name


def test_numeric_path_follows_the_symbolic_trajectories() -> None:
    t = np.linspace(0.0, 20.0, 201)
    for system, p0 in ((fig2_system(), None), (fig10_system("lamb"), FIG10_P0)):
        a = reference.integrate(system, t, p0=p0)
        b = reference.integrate(replace(system, coefficients=co.coefficients_for(system.variant)),
                                t, p0=p0)  # fmt: skip
        assert np.max(np.abs(a.p - b.p)) < 1e-10  # measured 4e-12 over 60 s


@pytest.mark.slow  # 4 s; test_exact_variant checks energy through the plugin by default
def test_exact_reference_conserves_energy_and_momentum() -> None:
    """Held mass, undamped compliant mass: the fluid's energy exchange with the spheres is
    conservative with exact coefficients too, down to contact (where the run stops)."""
    system = oblique_system("exact")
    state0 = reference.initial_state(system, ((-2.5, 1.0), (1.0, -0.5)), compliant_s0=(0.0, 0.6))
    sol = reference.integrate(system, np.linspace(0.0, 30.0, 1501), state0=state0)
    assert sol.t[-1] > 10.0
    d = np.linalg.norm(sol.p[:, 1] - sol.p[:, 0], axis=-1)
    assert d.min() < 1.05 * 3.5  # into the near field, where the series fail
    E = reference.energy(system, sol)
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-8
    P = reference.momentum(system, sol)
    scale = 5.0 * np.max(np.abs(sol.s_dot[:, 1]))  # the compliant mass's momentum, mu2 |s2'|
    # measured 1.2e-7 absolute: the table's cubic splines make the force only C^1 in d, which
    # costs DOP853 accuracy (the same system with the series: 5e-11)
    assert np.max(np.abs(P - P[0])) < 1e-7 * scale
    # it is not the paper's motion
    paper = reference.integrate(replace(system, variant="paper"), sol.t, state0=state0)
    n = min(paper.t.size, sol.t.size)
    assert np.max(np.abs(paper.p[:n] - sol.p[:n])) > 1e-3


def test_a_coefficients_object_must_provide_at() -> None:
    with pytest.raises(TypeError, match="coefficients"):
        replace(fig2_system(), coefficients="exact")


# --------------------------------------------------------------------------------------------
# The main job's scenarios
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fig2_result(main_job):
    """fig2_exact of the session's main job (tests/conftest.py, horizon 0.25)."""
    return main_job[1]["fig2_exact"]


def test_fig2_exact_mujoco_follows_the_reference(fig2_result) -> None:
    for key, metric in fig2_result.metrics.items():
        assert metric.ok, (key, metric)
    assert fig2_result.figure.stat().st_size > 10_000
    assert fig2_result.data["parameters"]["variant"] == "exact"


def test_along_the_line_converged_coefficients_attract_sooner(fig2_result) -> None:
    for s in np.linspace(1.0, 3.0, 21):
        e, p = co.EXACT.at(1.0, 2.0, 2.0, 4.0 * s), co.PAPER.at(1.0, 2.0, 2.0, 4.0 * s)
        assert abs(e.value[0]) > abs(p.value[0]) and abs(e.value[2]) > abs(p.value[2])
    times = fig2_result.data["contact_time"]
    assert times["reference_paper"] == pytest.approx(78.47, abs=0.05)  # the paper's Fig. 2
    assert times["reference_exact"] < times["reference_paper"]


def test_exact_coefficients_scenario(main_job) -> None:
    result = main_job[1]["exact_coefficients"]  # (its horizon changes nothing)
    for key, metric in result.metrics.items():
        assert metric.ok, (key, metric)
    assert result.figure.stat().st_size > 10_000
    assert any("| 2.000 |" in note for note in result.notes)  # the table, from contact
    fig4 = builder.line_compliant(k=45.0)
    for config in (fig4, builder.perpendicular()):
        assert ec.band_edges(config, co.PAPER, 8.0) == pytest.approx(transfer.zero_pole(config))
    # Fig. 4: a larger self excess makes M2 heavier and lowers the pole
    assert ec.band_edges(fig4, co.EXACT, 4.4)[1] < ec.band_edges(fig4, co.PAPER, 4.4)[1]


def test_three_spheres_the_middle_sphere_screens_the_outer_pair(main_job) -> None:
    result = main_job[1]["three_spheres"]  # (its horizon changes nothing)
    for key, metric in result.metrics.items():
        assert metric.ok, (key, metric)
    table = result.data["table"]
    many, pair = table["many-body"], table["pairwise exact"]
    assert abs(many["outer coupling along"]) < 0.8 * abs(pair["outer coupling along"])
    ratios = np.array(result.data["outer_coupling_ratio_minus_1"]["along"])
    assert np.all(ratios < 0) and np.all(np.diff(np.abs(ratios)) < 0)  # fades with spacing
    assert any("runs with the many-body solve" in note for note in result.notes)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fig2_exact", "fig10_exact"])
def test_full_horizon_exact_scenarios(tmp_path, name) -> None:
    result = SCENARIOS[name](tmp_path)
    assert "contact_time" in result.metrics  # MuJoCo reached contact
    for key, metric in result.metrics.items():
        assert metric.ok, (key, metric)
