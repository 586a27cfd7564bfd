"""Spheres on one line (hydro_plugin.exact.chain): the converged reference for touching chains.

Specifications: two spheres are the coaxial pair and, touching, the zeta(3) closed forms; three
spheres on a tilted line are the general 3-D multipole solve; touching chains converge under
the extrapolation; bad input is refused by name.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import zeta

from hydro_plugin.exact import chain, coaxial, multipole


def _line(gaps, radii, e=(1.0, 0.0, 0.0)) -> np.ndarray:
    e = np.asarray(e, dtype=float) / np.linalg.norm(e)
    s = [0.0]
    for k, g in enumerate(gaps):
        s.append(s[-1] + radii[k] + radii[k + 1] + g)
    return np.array(s)[:, None] * e


def test_two_spheres_are_the_coaxial_pair() -> None:
    """Every excess entry of a chain of two (unequal radii, L = 40) is coaxial's to 1e-15."""
    R = np.array([1.0, 0.6])
    A = chain.chain_added_mass_at(_line([0.7], R), R, 40)
    a1, a2, cx, b1, b2, cy = coaxial.excess_at(40, 1.0, 0.6, 2.3)
    iso = (2.0 / 3.0) * math.pi * R**3
    got = [A[0, 0] - iso[0], A[3, 3] - iso[1], A[0, 3], A[1, 1] - iso[0], A[4, 4] - iso[1], A[1, 4]]
    np.testing.assert_allclose(got, [a1, a2, cx, b1, b2, cy], rtol=1e-14, atol=1e-15)


def test_two_touching_spheres_are_the_zeta3_closed_forms() -> None:
    """Equal spheres in contact, units rho x (sphere volume): Cs + Cc = (9/8) zeta(3) - 1 and
    Cs - Cc = (3/2) zeta(3) - 1 along the line, from the chain's even-degree extrapolation."""
    A, error = chain.chain_added_mass(_line([0.0], [1.0, 1.0]), np.ones(2), L_max=400)
    unit = 4.0 * math.pi / 3.0
    Cs, Cc, z3 = A[0, 0] / unit, A[0, 3] / unit, float(zeta(3))
    assert abs((Cs + Cc) - (9 / 8 * z3 - 1)) < 1e-12
    assert abs((Cs - Cc) - (1.5 * z3 - 1)) < 1e-9
    assert error < 1e-8


def test_three_spheres_on_a_tilted_line_are_the_general_solve() -> None:
    """Unequal spheres 0.1 R and 0.3 R apart on a line out of every coordinate plane: the
    chain's A at L = 60 is the 3-D multipole solve at L = 30 to 1e-9 of its largest entry."""
    R = np.array([1.0, 0.8, 1.2])
    C = _line([0.1, 0.3], R, e=(1.0, 2.0, 0.5))
    A = chain.chain_added_mass_at(C, R, 60)
    reference = multipole.added_mass_at(C, R, 30)
    assert np.abs(A - reference).max() < 1e-9 * np.abs(reference).max()


def test_touching_chains_converge_under_the_extrapolation() -> None:
    """Three touching equal spheres: the extrapolations from degrees up to 400 and up to 800
    agree to 1e-9 of A's largest entry (the squeeze flows converge only like L^-2: at L = 400
    itself A is still more than 1e-7 away), and each estimates its error below 1e-9."""
    C = _line([0.0, 0.0], np.ones(3))
    A4, e4 = chain.chain_added_mass(C, np.ones(3), L_max=400)
    A8, e8 = chain.chain_added_mass(C, np.ones(3), L_max=800)
    plain = chain.chain_added_mass_at(C, np.ones(3), 400)
    scale = np.abs(A8).max()
    assert np.abs(A4 - A8).max() < 1e-9 * scale
    assert np.abs(plain - A8).max() > 1e-7 * scale  # the extrapolation does the work
    assert max(e4, e8) < 1e-9, (e4, e8)


def test_bad_chains_are_refused_naming_the_sphere() -> None:
    C = _line([0.1, 0.1], np.ones(3))
    off = C.copy()
    off[1, 1] += 1e-3
    with pytest.raises(ValueError, match="sphere 1 .* off the line"):
        chain.chain_added_mass_at(off, np.ones(3), 10)
    inside = _line([0.1, -0.2], np.ones(3))
    with pytest.raises(ValueError, match="spheres 1 and 2 overlap"):
        chain.chain_added_mass_at(inside, np.ones(3), 10)
    folded = np.array([[0.0, 0, 0], [2.5, 0, 0], [0.0, 0, 0]])  # (no axis: was NaN)
    with pytest.raises(ValueError, match="spheres 0 and 2 overlap"):
        chain.chain_added_mass_at(folded, np.ones(3), 10)
    with pytest.raises(ValueError, match="sphere 1: radius 0.0 is not a positive finite number"):
        chain.chain_added_mass_at(C, np.array([1.0, 0.0, 1.0]), 10)
