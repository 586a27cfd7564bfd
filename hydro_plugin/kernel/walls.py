"""A and g of spheres beside a plane wall, by the method of images (issue 11, item 2).

Each sphere has a mirror image in the wall that moves mirror-wise; the fluid's energy is half that
of the doubled system (docs/design.md, walls). The doubled system's A2 and g2 come from
:func:`hydro_plugin.kernel.pairs.pair_terms` and are folded back onto the real spheres here.

Arrays are filled in place (no allocation), so the engine plugin can call these without the GIL.
"""

from __future__ import annotations

from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.pairs import pair_terms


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
