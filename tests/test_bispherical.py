"""Variant exact's two-sphere coefficients (the plugin's table) against a solution written
apart in bispherical coordinates (tests/bispherical.py), from contact to far apart: issue 11's
1e-6 relative, for radius ratios 1, 0.5 and 0.2. (The table's contact values, extrapolated
from degrees up to a fixed 400, had left ratio 0.2 up to 6.3e-6 off within 1e-3 of contact.)"""

from __future__ import annotations

import math

import bispherical
import numpy as np
import pytest

from hydro_plugin import exact

#: s - 1 = d / (R_1 + R_2) - 1: the near-contact form of the table (below 1e-3), its splines.
GAPS = (1e-6, 1e-5, 1e-4, 1e-2, 0.2, 1.0)


def _table(R_1: float, R_2: float, d: float) -> np.ndarray:
    """(alpha_1, alpha_2, C_x, beta_1, beta_2, C_y) from the table's blocks (rho = 1)."""
    phi_i, phi_j, phi_c, psi_i, psi_j, psi_c = exact.exact_pair_blocks(1.0, R_1, R_2, d)[:6]
    return np.array([phi_i + psi_i, phi_j + psi_j, phi_c + psi_c, phi_i, phi_j, phi_c])


def test_the_bispherical_solution_has_lambs_far_field() -> None:
    """The reference itself: at d = 100 the couplings are Lamb's leading -2 pi R1^3 R2^3 / d^3
    along the line and +pi R1^3 R2^3 / d^3 across it (next terms ~ (R / d)^3 relative)."""
    R_1, R_2, d = 1.0, 0.5, 100.0
    ref = bispherical.excess(R_1, R_2, d)
    lead = math.pi * R_1**3 * R_2**3 / d**3
    assert ref[2] == pytest.approx(-2 * lead, rel=1e-5)
    assert ref[5] == pytest.approx(lead, rel=1e-5)


@pytest.mark.parametrize("ratio", [1.0, 0.5, 0.2])
def test_the_table_is_the_bispherical_solution_down_to_contact(ratio: float) -> None:
    """Relative to each coefficient whole (a self term with the isolated (2/3) pi R^3, as the
    issue's Cs): within 1.4e-7 measured (the small sphere's self terms near contact, where the
    table's near-contact form is fitted); the excesses alone within 1.1e-6. At a fixed contact
    degree ratio 0.2 had been 1.9e-6 off at contact and 1.5e-6 at 1e-5 from it."""
    isolated = 2.0 * math.pi / 3.0 * np.array([1.0, ratio**3, 0.0, 1.0, ratio**3, 0.0])
    for gap in GAPS:
        d = (1.0 + ratio) * (1.0 + gap)
        ref = bispherical.excess(1.0, ratio, d)
        error = np.abs(_table(1.0, ratio, d) - ref) / np.abs(ref + isolated)
        assert np.max(error) < 1e-6, (gap, error)


@pytest.mark.parametrize("h", [1.02, 1.1, 2.0])
def test_a_sphere_beside_a_wall_is_the_bispherical_pair_with_its_image(h: float) -> None:
    """Issue 11's walls, 1e-6 at h/a >= 1.02: the plugin's added mass of a sphere of radius a
    beside a declared floor (variant exact, generalized_inertia) is that of the sphere and its
    image at d = 2h moving mirror-wise, half the pair's energy: A_11 - A_12 along the normal,
    A_11 + A_12 along the wall (bispherical, written apart)."""
    from test_walls import A_RADIUS, added_masses, walled

    normal, parallel = added_masses(walled(h * A_RADIUS, "exact"))
    alpha, _, C_x, beta, _, C_y = bispherical.excess(A_RADIUS, A_RADIUS, 2.0 * h * A_RADIUS)
    isolated = 2.0 * math.pi / 3.0 * A_RADIUS**3  # (rho = 1, as the walled model)
    assert normal == pytest.approx((isolated + alpha - C_x) / isolated, rel=1e-6)
    assert parallel == pytest.approx((isolated + beta + C_y) / isolated, rel=1e-6)
