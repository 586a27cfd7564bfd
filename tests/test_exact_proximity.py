"""Variant ``exact`` warns loudly when spheres come closer than the degree L chosen at qpos0
allows (issue 11: "the model must stay exact, or refuse loudly").

L is fixed at qpos0 (hydro_plugin/manybody_degree.py: energy conservation), and the error of A
grows like (lam/lam0)^(2L) as a pair's convergence rate lam = max_i xi_i/R_i rises above lam0,
the largest rate at qpos0 (docs/exact.md). Checked as physics: a run in which two spheres
approach to 2.2 R (qpos0: 2.5 R), where the independent numpy solver shows that A at the
model's L misses the declared tolerance, warns once per mjData through MuJoCo's warning path
(the run goes on), naming the two spheres, L, the tolerance and the remedy; a run that stays
within 2.45 R, where A still meets the tolerance, does not; a sphere swinging down towards a
wall names the sphere and the wall; the Python API warns (warnings.warn) for the close state.
A sphere with two close neighbours, whose error the pairs' reduction does not bring down
(docs/exact.md), is still never more than 10 x the tolerance off before the warning.

MuJoCo prints a warning on stdout through C's stdio (so capfd sees it only after a flush);
its Python hook for warnings is ``mujoco.set_mju_user_warning``, which the fixture uses.
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest

import hydro_plugin
from hydro_plugin import exact
from hydro_plugin.exact import chain, multipole
from hydro_plugin.exact.close_pairs import reduced_added_mass
from hydro_plugin.kernel.reduction_tables import pair_degree
from hydro_plugin.state import generalized_inertia
from mjcf.spring_spheres import spring_spheres_xml

TOLERANCE = 1e-6
SPACING = 2.5  # qpos0: three unit spheres on a line, 2.5 R apart
LINE = ((0.0, 0.0), (SPACING, 0.0), (2 * SPACING, 0.0))
STIFFNESS = 120.0  # sphere 0's spring: about two closest approaches in 400 steps of 5 ms


def line_model() -> mujoco.MjModel:
    """Sphere 0 on an x slider with a spring (rest at qpos0), spheres 1 and 2 fixed."""
    xml = spring_spheres_xml(
        LINE, "exact", TOLERANCE, axes="x", stiffness=STIFFNESS, fixed=(1, 2), integrator="RK4",
        timestep=5e-3,
    )  # fmt: skip
    return mujoco.MjModel.from_xml_string(xml)


def release(m: mujoco.MjModel, d: mujoco.MjData, start: float, steps: int) -> float:
    """Release sphere 0 at rest from x = start; the closest centre distance to sphere 1."""
    d.qpos[0] = start
    d.qvel[:] = 0.0
    closest = np.inf
    for _ in range(steps):
        mujoco.mj_step(m, d)
        closest = min(closest, float(d.geom_xpos[1, 0] - d.geom_xpos[0, 0]))  # spheres 0, 1
    return closest


def error_at_degree(gap: float, L: int) -> float:
    """The error of A at degree L, in units of its largest entry, with sphere 0 at centre
    distance `gap` from sphere 1: the numpy reference of the plugin's solve (the multipole
    solution with every pair's high degrees reduced and the pairs' converged near field,
    exact.close_pairs) against the numpy solver converged to 1e-9, a thousandth of the
    tolerance."""
    centres = np.array([[SPACING - gap, 0.0, 0.0], [SPACING, 0.0, 0.0], [2 * SPACING, 0.0, 0.0]])
    converged = exact.added_mass(centres, np.ones(3), tol=1e-9).A
    pairs = [(0, 1), (0, 2), (1, 2)]
    truncated = reduced_added_mass(centres, np.ones(3), L, pair_degree(L), pairs, shared=True)
    return float(np.abs(truncated - converged).max() / np.abs(converged).max())


def test_close_approach_warns_once_naming_the_pair(mujoco_warnings) -> None:
    """Released 0.3 R farther out, sphere 0 swings to 2.2 R from sphere 1 (twice), where the
    plain solve's error bound passes 10 x the tolerance: one warning (per mjData) naming 's0'
    and 's1', the degree and the tolerance; the run goes on (MuJoCo's warning, not an error).
    The bound holds: the error of the plugin's A there (with the pairs' near field) is below
    10 x the tolerance."""
    m = line_model()
    fluid = hydro_plugin.check(m)
    L = fluid.degree
    assert L >= 3 and mujoco_warnings == []  # the many-body solve; qpos0 itself is fine
    d = mujoco.MjData(m)
    closest = release(m, d, -0.3, 400)
    assert closest < SPACING - 0.28, closest  # it came in to about 2.2 R
    assert np.isfinite(d.qpos).all()
    lost = error_at_degree(closest, L)
    print(f"L = {L}: closest {closest:.4f} R, error of A there {lost:.1e}")
    assert lost < 10 * TOLERANCE
    assert len(mujoco_warnings) == 1, mujoco_warnings
    message = mujoco_warnings[0]
    assert message.startswith("fluid plugin: fluid spheres 's0' and 's1' are closer than")
    assert f"L = {L} " in message and f"tolerance {TOLERANCE:g}" in message
    assert "declare qpos0 at the closest approach" in message
    # once per mjData: another one warns again, at its first close evaluation
    d2 = mujoco.MjData(m)
    d2.qpos[0] = 0.3
    mujoco.mj_forward(m, d2)
    assert mujoco_warnings[1:] == [message]


def test_run_near_qpos0_does_not_warn(mujoco_warnings) -> None:
    """Released 0.05 R farther out, sphere 0 comes no closer than 2.45 R, where A still meets
    the tolerance: no warning."""
    m = line_model()
    L = hydro_plugin.check(m).degree
    d = mujoco.MjData(m)
    closest = release(m, d, -0.05, 400)
    assert SPACING - 0.06 < closest < SPACING - 0.04, closest
    assert error_at_degree(closest, L) < TOLERANCE
    assert mujoco_warnings == []


def test_sphere_near_a_wall_names_the_wall(mujoco_warnings) -> None:
    """Two unit spheres at height 2 above the floor, 5 apart (the slowest rate at qpos0: each
    sphere with its image, 4 apart); sphere 0 swings on a vertical spring down to about 1.5:
    one warning naming sphere 's0' and wall 'floor'."""
    xml = spring_spheres_xml(
        ((0.0, 0.0, 2.0), (5.0, 0.0, 2.0)), "exact", TOLERANCE, axes="z", stiffness=STIFFNESS,
        fixed=(1,), integrator="Euler", timestep=5e-3,
    )  # fmt: skip
    xml = xml.replace(
        '<config key="tolerance"', '<config key="walls" value="floor"/><config key="tolerance"'
    ).replace(
        "<worldbody>",
        '<worldbody><geom name="floor" type="plane" size="20 20 1" contype="0" conaffinity="0"/>',
    )
    m = mujoco.MjModel.from_xml_string(xml)
    assert hydro_plugin.check(m).manybody
    d = mujoco.MjData(m)
    d.qpos[0] = 0.5
    lowest = np.inf
    for _ in range(150):
        mujoco.mj_step(m, d)
        lowest = min(lowest, float(d.geom_xpos[1, 2]))  # geom 0 is the floor
    assert lowest < 1.55, lowest
    assert len(mujoco_warnings) == 1, mujoco_warnings
    assert mujoco_warnings[0].startswith("fluid plugin: fluid sphere 's0' and wall 'floor' are")


def test_python_api_warns_for_the_close_state(mujoco_warnings) -> None:
    """hydro_plugin.state evaluates A at a state 2.2 R apart with a RuntimeWarning naming the
    pair; at qpos0 without one."""
    m = line_model()
    d = mujoco.MjData(m)
    with pytest.warns(RuntimeWarning, match="fluid spheres 's0' and 's1' are closer") as record:
        d.qpos[0] = 0.3
        generalized_inertia(m, d)
    assert len(record) == 1
    d.qpos[0] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        generalized_inertia(m, d)


def _cluster(shape: str, gap: float) -> np.ndarray:
    """Three unit spheres with gaps `gap` (in R) between the neighbours of `shape`: a line
    (sphere 1 between 0 and 2), an equilateral triangle (every pair), an L (sphere 1 at the
    corner)."""
    d = 2.0 + gap
    return d * np.array({
        "line": [[0, 0, 0], [1, 0, 0], [2, 0, 0]],
        "triangle": [[0, 0, 0], [1, 0, 0], [0.5, 0.5 * np.sqrt(3), 0]],
        "L-shape": [[0, 0, 0], [1, 0, 0], [1, 1, 0]],
    }[shape], dtype=float)  # fmt: skip


def _converged(centres: np.ndarray) -> np.ndarray:
    """A converged far below the tolerance: the chain's coaxial solve on a line at L = 200
    (at these gaps, 0.1 R and more, lam^400 < 1e-50), else the plain multipole solve at L = 30,
    whose change from L = 26 is checked."""
    if np.allclose(centres[:, 1], 0.0):
        return chain.chain_added_mass_at(centres, np.ones(3), 200)
    A = multipole.added_mass_at(centres, np.ones(3), 30)
    assert np.abs(A - multipole.added_mass_at(centres, np.ones(3), 26)).max() < (
        1e-2 * TOLERANCE * np.abs(A).max()
    )
    return A


@pytest.mark.parametrize(("shape", "gap0"), [("line", 0.2), ("triangle", 0.3), ("L-shape", 0.3)])
def test_a_cluster_closing_in_is_within_ten_tolerances_until_the_warning(
    mujoco_warnings, shape: str, gap0: float
) -> None:
    """Three spheres whose gaps shrink together from `gap0` at qpos0 by 8 % a time (MJCF model,
    x, y, z sliders on each sphere): at every configuration before the plugin's warning the
    plugin's A (generalized_inertia less MuJoCo's M) is within 10 x the tolerance of its
    largest entry from the converged A, and the warning comes before the gaps reach a third of
    gap0. The pairs' reduction leaves such clusters at the plain solve's rate of convergence,
    so the warning's bound is the one that matters here (measured: 0.7 to 0.8 x the tolerance
    at the last silent step; 0.4 to 3 x right at the warning's threshold,
    scripts/near_contact.py)."""
    centres0 = _cluster(shape, gap0)
    m = mujoco.MjModel.from_xml_string(spring_spheres_xml(centres0, "exact", TOLERANCE))
    d = mujoco.MjData(m)
    M = np.zeros((m.nv, m.nv))
    gap, silent = gap0, []
    while not mujoco_warnings and gap > gap0 / 3:
        d.qpos[:] = (_cluster(shape, gap) - centres0).ravel()
        mujoco.mj_forward(m, d)
        if not mujoco_warnings:
            silent.append(gap)
        gap *= 0.92
    assert mujoco_warnings and "are closer than" in mujoco_warnings[0], (shape, gap)
    assert len(silent) >= 2, silent  # qpos0 and at least one closer configuration
    for gap in (silent[0], silent[-1]):  # qpos0, where the error is smallest, and the last
        d.qpos[:] = (_cluster(shape, gap) - centres0).ravel()
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # the Python API agrees: no warning
            A = generalized_inertia(m, d) - M
        reference = _converged(_cluster(shape, gap))
        error = np.abs(A - reference).max() / np.abs(reference).max()
        print(f"{shape}: gap {gap:.4f} R, L = {hydro_plugin.check(m).degree}: {error:.1e}")
        assert error < (TOLERANCE if gap == gap0 else 10 * TOLERANCE), (gap, error)
