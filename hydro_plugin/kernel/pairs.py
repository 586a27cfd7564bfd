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

from hydro_plugin.kernel.coefficients import EXACT, LAMB, PAPER, added_mass, pair_blocks
from hydro_plugin.kernel.exact import exact_blocks
from hydro_plugin.kernel.jit import inline, kernel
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


@inline
def remove_ballast(ballast, A):
    """A <- A - diag(ballast) at each sphere centre: the part of the isolated added mass that
    MuJoCo carries as a point mass welded at the centre (mjcf.schema); the velocity force is
    unchanged, since A_0 is constant."""
    for s in range(ballast.shape[0]):
        for k in range(3):
            A[3 * s + k, 3 * s + k] -= ballast[s]


@inline
def plugin_share(ballast, rotating, c, A, g):
    """A, g <- the part of the fluid's inertia and velocity force that the plugin adds: A less
    the ballast MuJoCo carries, then g - A c with c = J' q' (only on rotating chains: c = 0 on
    slide chains). The order matters: MuJoCo's bias force already holds the ballast's
    velocity-product force, so it must not be in the A that multiplies c."""
    remove_ballast(ballast, A)
    if rotating:
        velocity_product(A, c, g)


@inline
def pair_terms_inline(rho, variant, radii, P, V, A, g, table):
    """:func:`pair_terms`, inlined into its caller, so that a constant variant drops the others'
    code from the loop over pairs (the engine plugin's :func:`paper_pair_terms`)."""
    n = radii.shape[0]
    for s in range(n):  # every block of A is written: the diagonal ones here, the others once
        isolated = added_mass(rho, radii[s])
        g[3 * s] = 0.0
        g[3 * s + 1] = 0.0
        g[3 * s + 2] = 0.0
        for a in range(3):
            for b in range(3):
                A[3 * s + a, 3 * s + b] = isolated if a == b else 0.0
    p = -1
    for i in range(n):
        bi = 3 * i
        vi0, vi1, vi2 = V[bi], V[bi + 1], V[bi + 2]
        vii = vi0 * vi0 + vi1 * vi1 + vi2 * vi2
        gi0 = 0.0
        gi1 = 0.0
        gi2 = 0.0
        for j in range(i + 1, n):
            p += 1
            bj = 3 * j
            r0, r1, r2, d = separation(P, i, j)
            if not d > MIN_SEPARATION_FRACTION * (radii[i] + radii[j]):
                return p
            inv = 1.0 / d
            e0, e1, e2 = r0 * inv, r1 * inv, r2 * inv
            if variant == EXACT:
                blocks = exact_blocks(table, rho, radii[i], radii[j], d)
            else:
                blocks = pair_blocks(rho, radii[i], radii[j], d, variant)
            # S_i, S_j added to the diagonal blocks, C written to (i, j) and (j, i)
            add_blocks(A, bi, bj, blocks, e0, e1, e2, False)
            vj0, vj1, vj2 = V[bj], V[bj + 1], V[bj + 2]
            fi0, fi1, fi2, fj0, fj1, fj2 = pair_force(
                blocks, e0, e1, e2, inv, vi0, vi1, vi2, vii, vj0, vj1, vj2
            )
            gi0 += fi0
            gi1 += fi1
            gi2 += fi2
            g[bj] += fj0
            g[bj + 1] += fj1
            g[bj + 2] += fj2
        g[bi] += gi0
        g[bi + 1] += gi1
        g[bi + 2] += gi2
    return -1


@kernel
def paper_pair_terms(rho, radii, P, V, A, g, table):
    """:func:`pair_terms` of variant PAPER."""
    return pair_terms_inline(rho, PAPER, radii, P, V, A, g, table)


@kernel
def lamb_pair_terms(rho, radii, P, V, A, g, table):
    """:func:`pair_terms` of variant LAMB."""
    return pair_terms_inline(rho, LAMB, radii, P, V, A, g, table)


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
    return pair_terms_inline(rho, variant, radii, P, V, A, g, table)


@inline
def pair_force(blocks, e0, e1, e2, inv, vi0, vi1, vi2, vii, vj0, vj1, vj2):
    """The velocity force -(dB/dt) v + dT/dP of one pair on sphere i and on sphere j (six
    numbers), from its blocks (the 12 numbers of pair_blocks), the unit vector e from i to j,
    inv = 1/d, the velocities and vii = |v_i|^2; the formulas of :func:`pair_terms`."""
    _, _, _, psi0, psi1, psi2, dphi0, dphi1, dphi2, dpsi0, dpsi1, dpsi2 = blocks
    rd0, rd1, rd2 = vj0 - vi0, vj1 - vi1, vj2 - vi2  # r'
    er = e0 * rd0 + e1 * rd1 + e2 * rd2
    ei = e0 * vi0 + e1 * vi1 + e2 * vi2
    ej = e0 * vj0 + e1 * vj1 + e2 * vj2
    vjj = vj0 * vj0 + vj1 * vj1 + vj2 * vj2
    vij = vi0 * vj0 + vi1 * vj1 + vi2 * vj2
    ri = rd0 * vi0 + rd1 * vi1 + rd2 * vi2
    rj = rd0 * vj0 + rd1 * vj1 + rd2 * vj2
    q0, q1, q2 = psi0 * inv, psi1 * inv, psi2 * inv  # psi / d
    # dT/dr = c_e e + c_vi vi + c_vj vj:
    # 1/2 grad(vi, vi; S_i) + 1/2 grad(vj, vj; S_j) + grad(vi, vj; C)
    c_e = (
        0.5 * (dphi0 * vii + (dpsi0 - 2.0 * q0) * ei * ei)
        + 0.5 * (dphi1 * vjj + (dpsi1 - 2.0 * q1) * ej * ej)
        + dphi2 * vij
        + (dpsi2 - 2.0 * q2) * ei * ej
    )
    c_vi = q0 * ei + q2 * ej
    c_vj = q1 * ej + q2 * ei
    # (dB/dt) w = a w + b e + c r' for (S_i, vi), (S_j, vj), (C, vj), (C, vi)
    a_ii, a_jj, a_c = dphi0 * er, dphi1 * er, dphi2 * er
    b_ii = dpsi0 * er * ei + q0 * (ri - 2.0 * er * ei)
    b_jj = dpsi1 * er * ej + q1 * (rj - 2.0 * er * ej)
    b_cj = dpsi2 * er * ej + q2 * (rj - 2.0 * er * ej)
    b_ci = dpsi2 * er * ei + q2 * (ri - 2.0 * er * ei)
    c_i = q0 * ei + q2 * ej  # r' coefficient of S_i vi + C vj
    c_j = q1 * ej + q2 * ei  # r' coefficient of S_j vj + C vi
    # g_i += -(S_i' vi + C' vj) - dT/dr, g_j += -(S_j' vj + C' vi) + dT/dr
    e_i = b_ii + b_cj + c_e
    e_j = b_jj + b_ci - c_e
    fi0 = -(a_ii * vi0 + a_c * vj0 + e_i * e0 + c_i * rd0 + c_vi * vi0 + c_vj * vj0)
    fi1 = -(a_ii * vi1 + a_c * vj1 + e_i * e1 + c_i * rd1 + c_vi * vi1 + c_vj * vj1)
    fi2 = -(a_ii * vi2 + a_c * vj2 + e_i * e2 + c_i * rd2 + c_vi * vi2 + c_vj * vj2)
    fj0 = c_vi * vi0 + c_vj * vj0 - (a_jj * vj0 + a_c * vi0 + e_j * e0 + c_j * rd0)
    fj1 = c_vi * vi1 + c_vj * vj1 - (a_jj * vj1 + a_c * vi1 + e_j * e1 + c_j * rd1)
    fj2 = c_vi * vi2 + c_vj * vj2 - (a_jj * vj2 + a_c * vi2 + e_j * e2 + c_j * rd2)
    return fi0, fi1, fi2, fj0, fj1, fj2


@inline
def add_blocks(A, bi, bj, blocks, e0, e1, e2, add_coupling):
    """The pair's blocks (phi I + psi e e^T from the first six of its 12 numbers) into A: S_i
    and S_j added to the diagonal blocks at bi and bj, C written (or, add_coupling, added) to
    (bi, bj) and (bj, bi)."""
    phi0, phi1, phi2, psi0, psi1, psi2 = (
        blocks[0],
        blocks[1],
        blocks[2],
        blocks[3],
        blocks[4],
        blocks[5],
    )
    _add_block(A, bi, bi, phi0, psi0, e0, e1, e2, True)
    _add_block(A, bj, bj, phi1, psi1, e0, e1, e2, True)
    _add_block(A, bi, bj, phi2, psi2, e0, e1, e2, add_coupling)
    _add_block(A, bj, bi, phi2, psi2, e0, e1, e2, add_coupling)


@kernel
def _add_block(A, r, c, phi, psi, e0, e1, e2, add):
    """A[r:r+3, c:c+3] (+)= phi I + psi e e^T."""
    p00, p01, p02 = phi + psi * e0 * e0, psi * e0 * e1, psi * e0 * e2
    p11, p12, p22 = phi + psi * e1 * e1, psi * e1 * e2, phi + psi * e2 * e2
    if add:
        A[r, c] += p00
        A[r, c + 1] += p01
        A[r, c + 2] += p02
        A[r + 1, c] += p01
        A[r + 1, c + 1] += p11
        A[r + 1, c + 2] += p12
        A[r + 2, c] += p02
        A[r + 2, c + 1] += p12
        A[r + 2, c + 2] += p22
    else:
        A[r, c] = p00
        A[r, c + 1] = p01
        A[r, c + 2] = p02
        A[r + 1, c] = p01
        A[r + 1, c + 1] = p11
        A[r + 1, c + 2] = p12
        A[r + 2, c] = p02
        A[r + 2, c + 1] = p12
        A[r + 2, c + 2] = p22
