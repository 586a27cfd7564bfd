"""Spheres whose centres lie on one line (a chain): the converged added mass, down to contact.

Why: a sphere with two close neighbours is where the pairs' reduction
(:mod:`hydro_plugin.exact.close_pairs`, and the plugin's solve built on it) is least accurate,
and the general solver (:mod:`hydro_plugin.exact.multipole`) cannot reach contact. When every
centre lies on one axis, though, the whole N-sphere multipole system splits by the azimuthal
order m exactly as the two-sphere one does (:mod:`hydro_plugin.exact.coaxial`, whose coaxial
translations and isolated solution it uses): a rigid translation drives m = 0 (along the axis)
and m = 1 (across it), each a real system of N L unknowns, so that degrees in the hundreds are
affordable and a chain of touching spheres has a converged reference. No reduction and no
rotation enter: it is independent of close_pairs and of the plugin.

With x = x0 + delta per order, (I - M) delta = M x0 (M_st the translation from sphere t to
sphere s), and the excess over the isolated added masses is
A_kl - delta_kl (2/3) pi rho R_k^3 = -4 pi rho R_l^2 delta^(k)_{l,1} (coaxial's formula, summed
over every other sphere). At contact the squeeze motions converge like L^-2 (with logs); the
end-to-end couplings of a chain alternate with the parity of L, so :func:`chain_added_mass`
extrapolates from even degrees only (coaxial's error model): with degrees 200..800, about 1e-10
of A's largest entry for three touching spheres (tests/test_chain.py, docs/exact.md).
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.exact.blas_threads import single_blas_thread
from hydro_plugin.exact.coaxial import _translation, extrapolate
from hydro_plugin.exact.spheres import checked_spheres


def _axis(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e, s): the unit axis through the first and last centre and each centre's coordinate on
    it; refuses centres off the line (naming the sphere) and spheres that overlap."""
    checked_spheres(centres, radii, touching=True, least=2)
    e = centres[-1] - centres[0]
    e = e / np.linalg.norm(e)
    s = (centres - centres[0]) @ e
    scale = float(np.max(np.abs(s)))
    for k, c in enumerate(centres):
        off = float(np.linalg.norm(c - centres[0] - s[k] * e))
        if off > 1e-12 * scale:
            raise ValueError(f"sphere {k} is {off:.3g} off the line of spheres 0 and "
                             f"{len(radii) - 1}: not a chain")  # fmt: skip
    return e, s


@single_blas_thread()
def chain_excess(s: np.ndarray, radii: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray]:
    """The excess (along, across), each n x n (rho = 1), of spheres of `radii` at coordinates
    `s` on one axis, at degree L: the truncated system as it is (contact included)."""
    n = len(radii)
    out = []
    for m in (0, 1):
        K = L - max(1, m) + 1
        S = np.eye(n * K)
        rhs = np.zeros((n * K, n))
        for a in range(n):
            for b in range(n):
                if a != b:
                    M = _translation(m, L, radii[a], radii[b], s[b] - s[a])
                    S[a * K : (a + 1) * K, b * K : (b + 1) * K] = -M
                    rhs[a * K : (a + 1) * K, b] = M[:, 0] * (-0.5 * radii[b])
        delta = np.linalg.solve(S, rhs)
        E = np.array([[-4.0 * math.pi * radii[b] ** 2 * delta[b * K, k] for b in range(n)]
                      for k in range(n)])  # fmt: skip
        out.append(0.5 * (E + E.T))
    return out[0], out[1]


def _assemble(e: np.ndarray, radii: np.ndarray, along: np.ndarray, across: np.ndarray,
              rho: float) -> np.ndarray:  # fmt: skip
    """A (3n x 3n, sphere s at [3s, 3s + 3)) from the excess along and across e."""
    ee = np.outer(e, e)
    A = np.kron(along, ee) + np.kron(across, np.eye(3) - ee)
    A += np.kron(np.diag((2.0 / 3.0) * math.pi * radii**3), np.eye(3))
    return rho * A


def chain_added_mass_at(centres, radii, L: int, rho: float = 1.0) -> np.ndarray:
    """A (3n x 3n) of spheres on one line at the fixed degree L."""
    centres, radii = np.asarray(centres, dtype=float), np.asarray(radii, dtype=float)
    e, s = _axis(centres, radii)
    return _assemble(e, radii, *chain_excess(s, radii, L), rho)


def chain_added_mass(centres, radii, rho: float = 1.0, L_max: int = 800) -> tuple:
    """(A, error): A (3n x 3n) of spheres on one line, extrapolated in L, from ten even degrees
    between L_max / 4 and L_max fitted by coaxial's model (constant plus L^-2 and L^-3 with
    logs; the constant is taken), and error, twice the change of A when the two highest degrees
    are left out, relative to A's largest entry (an estimate, as in coaxial.contact_excess:
    for touching chains of unequal spheres at L_max = 800 the change to L_max = 1600 was 0.8
    to 1.25 times it, near a floor of about 1e-11). Away from contact the degrees have converged
    and the fit returns them."""
    centres, radii = np.asarray(centres, dtype=float), np.asarray(radii, dtype=float)
    e, s = _axis(centres, radii)
    Ls = np.unique(2 * np.round(np.geomspace(L_max / 4, L_max, 10) / 2).astype(int))
    hi, lo = extrapolate(Ls, [np.concatenate(chain_excess(s, radii, int(L))) for L in Ls])
    n = len(radii)
    A = _assemble(e, radii, hi[:n], hi[n:], rho)
    A_lo = _assemble(e, radii, lo[:n], lo[n:], rho)
    return A, 2.0 * float(np.abs(A - A_lo).max() / np.abs(A).max())
