"""Generalized fluid forces of the Lamb Lagrangian (Eqs. 3, 9, 11, 12), for any number of spheres.

Pair kinetic energy
-------------------
For a pair (i, j) with r = p_j - p_i, d = |r|, e = r / d, the fluid kinetic energy in excess of
the isolated added masses (which MuJoCo carries as body mass) is

    T_ij = 1/2 v_i.S_i v_i + 1/2 v_j.S_j v_j + v_i.C v_j,

with every block of the form B = phi(d) I + psi(d) e e^T:

- S_i: phi = beta_i (transverse excess of M_i), psi = alpha_i - beta_i, where alpha_i is the
  line-of-centres excess of M_i (Eq. 3) and beta_i its transverse excess (Eq. 9, variant).
- C: phi = N_y, psi = -(N_x + N_y), so that e.C e = -N_x (Eq. 3) and C = +N_y across (Eq. 9).

This is Eq. 12: T_x along the turning line of centres plus T_y across it (Eq. 11), written with the
projector e e^T instead of the angle theta, which also makes it valid in three dimensions. Three
or more spheres superpose pairwise.

Forces
------
With sphere velocities V and the configuration-dependent inertia A(P), the force the fluid exerts
on sphere i is  F_i = -(A V')_i + g_i  with  g = -(dA/dt) V + dT/dP  (Euler-Lagrange with the
kinetic energy T = 1/2 V.A V). Generalized forces follow with the constant centre Jacobian J:
A_q = J^T A J, G_q = J^T g. How MuJoCo is made to honour the -A_q q'' term is the business of
:mod:`hydro_plugin.callback`.

Contact: the series diverges as d -> 0, so the coefficients are evaluated at max(d, R_i + R_j)
(spheres in soft contact overlap slightly). Forces then stay finite at and after contact; the
clamped Lagrangian is still a Lagrangian, so energy stays consistent.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.fluid_model import FluidModel
from hydro_plugin.lamb import N_x, longitudinal_excess, transverse_excess

#: Centre distances below this fraction of R_i + R_j are treated as a broken state.
MIN_SEPARATION_FRACTION = 1e-6


def pair_blocks(
    rho: float, R_i: float, R_j: float, d: float, variant: str
) -> tuple[tuple[float, float, float], ...]:
    """(phi, psi, dphi/dd, dpsi/dd) of the blocks (S_i, S_j, C) of a pair, each a 3-tuple.

    The coefficients are those of Eqs. 3 and 9 (with the variant's transverse self term),
    evaluated at max(d, R_i + R_j); their d-derivatives vanish inside that contact distance.
    """
    contact = R_i + R_j
    dc = max(d, contact)
    alpha_i = longitudinal_excess(rho, R_i, R_i, R_j, dc)
    alpha_j = longitudinal_excess(rho, R_j, R_i, R_j, dc)
    beta_i = transverse_excess(rho, R_i, R_i, R_j, dc, variant)
    beta_j = transverse_excess(rho, R_j, R_i, R_j, dc, variant)
    n_x = N_x(rho, R_i, R_j, dc)
    n_y = 0.5 * n_x  # Eq. 9
    phi = (beta_i, beta_j, n_y)
    psi = (alpha_i - beta_i, alpha_j - beta_j, -(n_x + n_y))
    if d < contact:
        return phi, psi, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    # S ~ d^-6, C ~ d^-3
    dphi = (-6.0 * phi[0] / d, -6.0 * phi[1] / d, -3.0 * phi[2] / d)
    dpsi = (-6.0 * psi[0] / d, -6.0 * psi[1] / d, -3.0 * psi[2] / d)
    return phi, psi, dphi, dpsi


def _check_distance(fluid: FluidModel, i: int, j: int, d: float) -> None:
    if not d > MIN_SEPARATION_FRACTION * (fluid.spheres[i].R + fluid.spheres[j].R):
        raise FloatingPointError(
            f"fluid spheres '{fluid.spheres[i].name}' and '{fluid.spheres[j].name}' have "
            f"coincident centres (distance {d:.3g}); the line of centres is undefined"
        )


def pair_terms(
    fluid: FluidModel, centres: np.ndarray, velocities: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """A(P), the fluid inertia beyond the isolated added masses (3n, 3n), and, when velocities
    (n, 3) are given, g = -(dA/dt) V + dT/dP per sphere (n, 3).

    Plain-float arithmetic per pair: for the handful of spheres these models hold it is several
    times faster than small numpy operations.
    """
    n = len(fluid.spheres)
    A = np.zeros((3 * n, 3 * n))
    g = None if velocities is None else np.zeros((n, 3))
    P = centres.tolist()
    V = None if velocities is None else velocities.tolist()
    for i, j in fluid.pairs:
        pi, pj = P[i], P[j]
        r = (pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2])
        d = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        _check_distance(fluid, i, j, d)
        e = (r[0] / d, r[1] / d, r[2] / d)
        phi, psi, dphi, dpsi = pair_blocks(
            fluid.rho, fluid.spheres[i].R, fluid.spheres[j].R, d, fluid.variant
        )
        for a in range(3):
            for b in range(3):
                delta = 1.0 if a == b else 0.0
                ee = e[a] * e[b]
                A[3 * i + a, 3 * i + b] += phi[0] * delta + psi[0] * ee
                A[3 * j + a, 3 * j + b] += phi[1] * delta + psi[1] * ee
                c = phi[2] * delta + psi[2] * ee
                A[3 * i + a, 3 * j + b] += c
                A[3 * j + a, 3 * i + b] += c
        if g is not None:
            g_i, g_j = _pair_force(e, d, tuple(V[i]), tuple(V[j]), phi, psi, dphi, dpsi)
            g[i] += g_i
            g[j] += g_j
    return A, g


def added_inertia(fluid: FluidModel, centres: np.ndarray) -> np.ndarray:
    """Configuration-dependent fluid inertia A(P) beyond the isolated added masses, (3n, 3n)."""
    return pair_terms(fluid, centres, None)[0]


def _dot(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _pair_force(
    e: tuple[float, float, float],
    d: float,
    vi: tuple[float, float, float],
    vj: tuple[float, float, float],
    phi: tuple[float, float, float],
    psi: tuple[float, float, float],
    dphi: tuple[float, float, float],
    dpsi: tuple[float, float, float],
) -> tuple[list[float], list[float]]:
    """g_i, g_j of one pair: -(d/dt of its inertia blocks) V + dT/dP (plain floats, for speed).

    Each block B = phi I + psi e e^T. With r' = v_j - v_i:
      d/dr (a.B b) = phi' (a.b) e + psi' (e.a)(e.b) e + psi/d (a (e.b) + b (e.a) - 2 e (e.a)(e.b))
      (dB/dt) w    = phi' (e.r') w + psi' (e.r')(e.w) e
                     + psi/d (r' (e.w) + e (r'.w) - 2 e (e.r')(e.w))
    """
    rdot = (vj[0] - vi[0], vj[1] - vi[1], vj[2] - vi[2])
    er, ei, ej = _dot(e, rdot), _dot(e, vi), _dot(e, vj)
    # dT/dr: 1/2 grad(vi, vi; S_i) + 1/2 grad(vj, vj; S_j) + grad(vi, vj; C)
    vii, vjj, vij = _dot(vi, vi), _dot(vj, vj), _dot(vi, vj)
    c_e = (
        0.5 * (dphi[0] * vii + dpsi[0] * ei * ei - 2.0 * psi[0] / d * ei * ei)
        + 0.5 * (dphi[1] * vjj + dpsi[1] * ej * ej - 2.0 * psi[1] / d * ej * ej)
        + dphi[2] * vij
        + dpsi[2] * ei * ej
        - 2.0 * psi[2] / d * ei * ej
    )
    c_vi = psi[0] / d * ei + psi[2] / d * ej
    c_vj = psi[1] / d * ej + psi[2] / d * ei
    dT = [c_e * e[k] + c_vi * vi[k] + c_vj * vj[k] for k in range(3)]
    # (dB/dt) w = a_w w + b_w e + c_w r'
    ri, rj = _dot(rdot, vi), _dot(rdot, vj)

    def rate(b: int, w: tuple[float, float, float], ew: float, rw: float) -> list[float]:
        a_w = dphi[b] * er
        b_w = dpsi[b] * er * ew + psi[b] / d * (rw - 2.0 * er * ew)
        c_w = psi[b] / d * ew
        return [a_w * w[k] + b_w * e[k] + c_w * rdot[k] for k in range(3)]

    Si_vi, Sj_vj = rate(0, vi, ei, ri), rate(1, vj, ej, rj)
    C_vj, C_vi = rate(2, vj, ej, rj), rate(2, vi, ei, ri)
    g_i = [-(Si_vi[k] + C_vj[k]) - dT[k] for k in range(3)]
    g_j = [-(Sj_vj[k] + C_vi[k]) + dT[k] for k in range(3)]
    return g_i, g_j


def velocity_terms(fluid: FluidModel, centres: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """g = -(dA/dt) V + dT/dP for each sphere, shape (n, 3): the fluid force at zero acceleration.

    These are the velocity-dependent terms of the Euler-Lagrange equations of T (Eqs. 3, 9, 12):
    they carry Lamb's attraction and repulsion (whose averages are Eqs. 4 and 10).
    """
    return pair_terms(fluid, centres, velocities)[1]


def generalized_terms(
    fluid: FluidModel, centres: np.ndarray, qvel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(A_q, G_q): the generalized fluid inertia J^T A J (nv, nv) and force J^T g (nv,).

    The generalized fluid force at acceleration q'' is  -A_q q'' + G_q.
    """
    A, g = pair_terms(fluid, centres, (fluid.jac @ qvel).reshape(-1, 3))
    return fluid.jac.T @ A @ fluid.jac, fluid.jac.T @ g.ravel()


def excess_kinetic_energy(fluid: FluidModel, centres: np.ndarray, qvel: np.ndarray) -> float:
    """Fluid kinetic energy beyond the isolated added masses, 1/2 V.A(P) V."""
    V = fluid.jac @ qvel
    return 0.5 * float(V @ added_inertia(fluid, centres) @ V)


def excess_impulse(fluid: FluidModel, centres: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Fluid impulse beyond the isolated added masses, A(P) V, per sphere (n, 3)."""
    V = fluid.jac @ qvel
    return (added_inertia(fluid, centres) @ V).reshape(-1, 3)
