"""The fluid inertia A(P) of n spheres and its velocity terms, pair by pair (Eqs. 3, 9, 11, 12).

With sphere centres P and velocities V (each 3n, sphere s at [3s, 3s+3)), the fluid kinetic energy
is T = 1/2 V.A(P) V: A is the isolated added masses A_0 = diag((2/3) pi rho R_s^3) (each acts at
its sphere's centre) plus a sum of pair blocks
(:func:`hydro_plugin.kernel.coefficients.pair_blocks`). Three or more spheres superpose pairwise.
The Euler-Lagrange equations of T give the force the fluid exerts on the spheres,
F = -A V' + g with g = -(dA/dt) V + dT/dP: :func:`pair_terms` returns A and g.

Arrays are filled in place (no allocation), so the engine plugin can call these without the GIL.
"""

from __future__ import annotations

import numpy as np

from hydro_plugin.kernel.coefficients import EXACT, added_mass, pair_blocks
from hydro_plugin.kernel.exact import exact_blocks
from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.solve import velocity_product

#: Centre distances below this fraction of R_i + R_j are a broken state (no line of centres).
MIN_SEPARATION_FRACTION = 1e-6

#: Spheres in soft contact overlap slightly; an overlap (R_i + R_j - d) beyond this fraction of
#: the smaller radius means they passed into each other (a step too large for the closing
#: speed): the engine plugin stops such a simulation rather than return a wrong state.
MAX_OVERLAP_FRACTION = 0.25


@kernel
def separation(P, i, j):
    """r = p_j - p_i (three numbers) and d = |r|, for spheres i and j of the centres P (3n)."""
    r0 = P[3 * j] - P[3 * i]
    r1 = P[3 * j + 1] - P[3 * i + 1]
    r2 = P[3 * j + 2] - P[3 * i + 2]
    return r0, r1, r2, np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)


@kernel
def deepest_overlap(radii, P):
    """Index (pairs (i, j), i < j, in order) of the first pair that overlaps by more than
    MAX_OVERLAP_FRACTION of its smaller radius, or -1."""
    n = radii.shape[0]
    p = -1
    for i in range(n):
        for j in range(i + 1, n):
            p += 1
            d = separation(P, i, j)[3]
            if radii[i] + radii[j] - d > MAX_OVERLAP_FRACTION * min(radii[i], radii[j]):
                return p
    return -1


@kernel
def remove_ballast(ballast, A):
    """A <- A - diag(ballast) at each sphere centre: the part of the isolated added mass that
    MuJoCo carries as a point mass welded at the centre (mjcf.schema); the velocity force is
    unchanged, since A_0 is constant."""
    for s in range(ballast.shape[0]):
        for k in range(3):
            A[3 * s + k, 3 * s + k] -= ballast[s]


@kernel
def plugin_share(ballast, rotating, c, A, g):
    """A, g <- the part of the fluid's inertia and velocity force that the plugin adds: A less
    the ballast MuJoCo carries, then g - A c with c = J' q' (only on rotating chains: c = 0 on
    slide chains). The order matters: MuJoCo's bias force already holds the ballast's
    velocity-product force, so it must not be in the A that multiplies c."""
    remove_ballast(ballast, A)
    if rotating:
        velocity_product(A, c, g)


@kernel
def pair_terms(rho, variant, radii, P, V, A, g, table):
    """Fill A (3n, 3n) with the fluid inertia A_0 + A(P) and g (3n,) with -(dA/dt) V + dT/dP.

    `table` is the packed exact table of the (one) pair for variant EXACT
    (:func:`hydro_plugin.kernel.exact.pack`), unused otherwise (pass an empty array).

    Returns -1, or the index (pairs (i, j), i < j, in order) of the first pair whose centres
    coincide. For each block B = phi I + psi e e^T and r' = v_j - v_i:
      d/dr (a.B b) = phi' (a.b) e + psi' (e.a)(e.b) e + psi/d (a (e.b) + b (e.a) - 2 e (e.a)(e.b))
      (dB/dt) w    = phi' (e.r') w + psi' (e.r')(e.w) e
                     + psi/d (r' (e.w) + e (r'.w) - 2 e (e.r')(e.w))
    """
    n = radii.shape[0]
    A[:, :] = 0.0
    g[:] = 0.0
    for s in range(n):
        isolated = added_mass(rho, radii[s])
        for k in range(3):
            A[3 * s + k, 3 * s + k] = isolated
    p = -1
    for i in range(n):
        for j in range(i + 1, n):
            p += 1
            r0, r1, r2, d = separation(P, i, j)
            if not d > MIN_SEPARATION_FRACTION * (radii[i] + radii[j]):
                return p
            e = (r0 / d, r1 / d, r2 / d)
            if variant == EXACT:
                blocks = exact_blocks(table, rho, radii[i], radii[j], d)
            else:
                blocks = pair_blocks(rho, radii[i], radii[j], d, variant)
            phi0, phi1, phi2, psi0, psi1, psi2, dphi0, dphi1, dphi2, dpsi0, dpsi1, dpsi2 = blocks
            for a in range(3):
                for b in range(3):
                    delta = 1.0 if a == b else 0.0
                    ee = e[a] * e[b]
                    A[3 * i + a, 3 * i + b] += phi0 * delta + psi0 * ee
                    A[3 * j + a, 3 * j + b] += phi1 * delta + psi1 * ee
                    c = phi2 * delta + psi2 * ee
                    A[3 * i + a, 3 * j + b] += c
                    A[3 * j + a, 3 * i + b] += c
            vi = (V[3 * i], V[3 * i + 1], V[3 * i + 2])
            vj = (V[3 * j], V[3 * j + 1], V[3 * j + 2])
            rd = (vj[0] - vi[0], vj[1] - vi[1], vj[2] - vi[2])
            er = e[0] * rd[0] + e[1] * rd[1] + e[2] * rd[2]
            ei = e[0] * vi[0] + e[1] * vi[1] + e[2] * vi[2]
            ej = e[0] * vj[0] + e[1] * vj[1] + e[2] * vj[2]
            vii = vi[0] * vi[0] + vi[1] * vi[1] + vi[2] * vi[2]
            vjj = vj[0] * vj[0] + vj[1] * vj[1] + vj[2] * vj[2]
            vij = vi[0] * vj[0] + vi[1] * vj[1] + vi[2] * vj[2]
            ri = rd[0] * vi[0] + rd[1] * vi[1] + rd[2] * vi[2]
            rj = rd[0] * vj[0] + rd[1] * vj[1] + rd[2] * vj[2]
            # dT/dr = 1/2 grad(vi, vi; S_i) + 1/2 grad(vj, vj; S_j) + grad(vi, vj; C)
            c_e = (
                0.5 * (dphi0 * vii + dpsi0 * ei * ei - 2.0 * psi0 / d * ei * ei)
                + 0.5 * (dphi1 * vjj + dpsi1 * ej * ej - 2.0 * psi1 / d * ej * ej)
                + dphi2 * vij
                + dpsi2 * ei * ej
                - 2.0 * psi2 / d * ei * ej
            )
            c_vi = psi0 / d * ei + psi2 / d * ej
            c_vj = psi1 / d * ej + psi2 / d * ei
            # (dB/dt) w = a w + b e + c r' for (S_i, vi), (S_j, vj), (C, vj), (C, vi)
            a_ii, a_jj, a_c = dphi0 * er, dphi1 * er, dphi2 * er
            b_ii = dpsi0 * er * ei + psi0 / d * (ri - 2.0 * er * ei)
            b_jj = dpsi1 * er * ej + psi1 / d * (rj - 2.0 * er * ej)
            b_cj = dpsi2 * er * ej + psi2 / d * (rj - 2.0 * er * ej)
            b_ci = dpsi2 * er * ei + psi2 / d * (ri - 2.0 * er * ei)
            c_ii, c_jj = psi0 / d * ei, psi1 / d * ej
            c_cj, c_ci = psi2 / d * ej, psi2 / d * ei
            for k in range(3):
                dT = c_e * e[k] + c_vi * vi[k] + c_vj * vj[k]
                Si_vi = a_ii * vi[k] + b_ii * e[k] + c_ii * rd[k]
                Sj_vj = a_jj * vj[k] + b_jj * e[k] + c_jj * rd[k]
                C_vj = a_c * vj[k] + b_cj * e[k] + c_cj * rd[k]
                C_vi = a_c * vi[k] + b_ci * e[k] + c_ci * rd[k]
                g[3 * i + k] += -(Si_vi + C_vj) - dT
                g[3 * j + k] += -(Sj_vj + C_vi) + dT
    return -1


@kernel
def wall_terms(rho, variant, radii, P, V, A, g, table, wall, radii2, P2, V2, A2, g2):
    """A and g of n spheres beside one plane wall, by the method of images.

    wall = (point on the plane (3), unit normal (3)). Each sphere has a mirror image that moves
    mirror-wise (V' = R V, R = I - 2 n n^T); the fluid's energy is half that of the doubled system
    of 2n spheres, T = 1/4 W.A2 W with W = (V, R V): so A = 1/2 Jm^T A2 Jm and g = 1/2 Jm^T g2,
    Jm = (I; R), A2 and g2 being :func:`pair_terms` of the doubled system (scratch: radii2 (2n),
    P2, V2, g2 (6n), A2 (6n, 6n)). Returns pair_terms' status for the doubled system (pairs
    (i, n + i) are sphere-image pairs)."""
    n = radii.shape[0]
    nx, ny, nz = wall[3], wall[4], wall[5]
    normal = (nx, ny, nz)
    for s in range(n):
        radii2[s] = radii[s]
        radii2[n + s] = radii[s]
        h = (P[3 * s] - wall[0]) * nx + (P[3 * s + 1] - wall[1]) * ny
        h += (P[3 * s + 2] - wall[2]) * nz
        vn = V[3 * s] * nx + V[3 * s + 1] * ny + V[3 * s + 2] * nz
        for k in range(3):
            P2[3 * s + k] = P[3 * s + k]
            V2[3 * s + k] = V[3 * s + k]
            P2[3 * (n + s) + k] = P[3 * s + k] - 2.0 * h * normal[k]
            V2[3 * (n + s) + k] = V[3 * s + k] - 2.0 * vn * normal[k]
    status = pair_terms(rho, variant, radii2, P2, V2, A2, g2, table)
    if status >= 0:
        return status
    m3 = 3 * n
    for r in range(m3):
        for c in range(m3):
            acc = A2[r, c]
            for k in range(3):  # + A2[r, c'] R + R A2[r', c] + R A2[r', c'] R, blockwise
                cb, ck = 3 * (c // 3), c % 3
                rb, rk = 3 * (r // 3), r % 3
                Rck = (1.0 if k == ck else 0.0) - 2.0 * normal[k] * normal[ck]
                Rrk = (1.0 if k == rk else 0.0) - 2.0 * normal[rk] * normal[k]
                acc += A2[r, m3 + cb + k] * Rck + Rrk * A2[m3 + rb + k, c]
                for k2 in range(3):
                    Rk2c = (1.0 if k2 == ck else 0.0) - 2.0 * normal[k2] * normal[ck]
                    acc += Rrk * A2[m3 + rb + k, m3 + cb + k2] * Rk2c
            A[r, c] = 0.5 * acc
        rb, rk = 3 * (r // 3), r % 3
        acc = g2[r]
        for k in range(3):
            acc += ((1.0 if k == rk else 0.0) - 2.0 * normal[rk] * normal[k]) * g2[m3 + rb + k]
        g[r] = 0.5 * acc
    return -1
