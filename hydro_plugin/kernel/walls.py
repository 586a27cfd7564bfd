"""A and g of spheres beside plane walls, by the method of images (issue 11, item 2).

Each sphere has a mirror image in the wall that moves mirror-wise (V' = R V, R = I - 2 n n^T);
the fluid's energy is half that of the doubled system of 2n spheres (docs/design.md, walls):
T = 1/4 W.A2 W with W = (V, R V), so A = 1/2 Jm^T A2 Jm and g = 1/2 Jm^T g2, Jm = (I; R).

Mutually perpendicular walls (a floor and a side wall; a corner of three) generate a finite group
of reflections: copy c of each sphere is its image under the reflections in the walls whose bit
is set in c (c = 0: the sphere itself), R_c = I - 2 sum_{b in c} n_b n_b^T, and with k walls the
2^k copies fill space with a flow symmetric under every wall, whose energy is 2^k times the
fluid's: A = 2^-k sum_{c, c'} R_c A2_{cc'} R_c', g = 2^-k sum_c R_c g2_c (R_c symmetric).
A2 and g2 of the copies come from :func:`hydro_plugin.kernel.pairs.pair_terms` (pairwise
variants and the two-sphere ``exact`` table) or
:func:`hydro_plugin.kernel.near_field.corrected_terms` (``exact``, three or more copies: the
many-body solve with each pair's near field). The
restriction of the copies' Lagrangian to the symmetric submanifold gives the reduced forces
exactly (a holonomic, linear constraint).

Copies are laid out copy by copy, the real spheres first: sphere s of copy c is sphere c n + s
of the image system. Arrays are filled in place (no allocation), so the engine plugin can call
these without the GIL.
"""

from __future__ import annotations

from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.near_field import corrected_terms
from hydro_plugin.kernel.pairs import pair_terms


@kernel
def _copy_entry(wall, c, k, q):
    """Entry (k, q) of R_c = I - 2 sum_{b in c} n_b n_b^T: the product of the reflections of
    copy c (the walls are perpendicular, so they commute and the cross terms vanish)."""
    r = 1.0 if k == q else 0.0
    for b in range(wall.shape[0] // 6):
        if (c >> b) & 1:
            r -= 2.0 * wall[6 * b + 3 + k] * wall[6 * b + 3 + q]
    return r


@kernel
def mirror(radii, P, V, wall, radii2, P2, V2):
    """radii2, P2, V2 of the image system: each copy reflected, point and velocity, in its walls.

    wall = (point on the plane (3), unit normal (3)) per wall; 2^k copies of the n spheres."""
    n = radii.shape[0]
    nw = wall.shape[0] // 6
    for c in range(1 << nw):
        for s in range(n):
            t = c * n + s
            radii2[t] = radii[s]
            for k in range(3):
                P2[3 * t + k] = P[3 * s + k]
                V2[3 * t + k] = V[3 * s + k]
            for b in range(nw):
                if (c >> b) & 1:
                    o = 6 * b
                    h = 0.0
                    vn = 0.0
                    for k in range(3):
                        h += (P2[3 * t + k] - wall[o + k]) * wall[o + 3 + k]
                        vn += V2[3 * t + k] * wall[o + 3 + k]
                    for k in range(3):
                        P2[3 * t + k] -= 2.0 * h * wall[o + 3 + k]
                        V2[3 * t + k] -= 2.0 * vn * wall[o + 3 + k]


@kernel
def fold(wall, A2, g2, A, g):
    """A = 2^-k sum_{c, c'} R_c A2_{cc'} R_c' and g = 2^-k sum_c R_c g2_c (module docstring)."""
    m3 = A.shape[0]
    copies = A2.shape[0] // m3
    scale = 1.0 / copies
    for r in range(m3):
        rb, rk = r - r % 3, r % 3
        for col in range(m3):
            cb, ck = col - col % 3, col % 3
            acc = 0.0
            for a in range(copies):
                for k in range(3):
                    left = _copy_entry(wall, a, k, rk)
                    if left == 0.0:
                        continue
                    row = a * m3 + rb + k
                    for b in range(copies):
                        for q in range(3):
                            acc += left * A2[row, b * m3 + cb + q] * _copy_entry(wall, b, q, ck)
            A[r, col] = scale * acc
        acc = 0.0
        for a in range(copies):
            for k in range(3):
                acc += _copy_entry(wall, a, k, rk) * g2[a * m3 + rb + k]
        g[r] = scale * acc


@kernel
def real_pair(p, n, total):
    """The index among the n real spheres' pairs of pair p (pairs (i, j), i < j, in order) of
    the image system of `total` spheres, or -1 when p involves an image."""
    for i in range(total):
        row = total - i - 1
        if p < row:
            j = i + 1 + p
            return i * n - i * (i + 1) // 2 + (j - i - 1) if j < n else -1
        p -= row
    return -1


@kernel
def wall_terms(rho, variant, radii, P, V, A, g, table, wall, radii2, P2, V2, A2, g2):
    """A and g of n spheres beside k perpendicular plane walls, pair by pair, by the method of
    images (module docstring): :func:`pair_terms` of the 2^k n copies, folded back.

    wall: 6 k numbers (point, unit normal per wall); scratch radii2 (2^k n), P2, V2, g2
    (3 2^k n), A2 (3 2^k n, 3 2^k n). Returns pair_terms' status for the image system (pairs
    (i, j) with j >= n involve an image: :func:`real_pair`)."""
    mirror(radii, P, V, wall, radii2, P2, V2)
    status = pair_terms(rho, variant, radii2, P2, V2, A2, g2, table)
    if status >= 0:
        return status
    fold(wall, A2, g2, A, g)
    return -1


@kernel
def wall_manybody_terms(rho, radii, P, V, L, A, g, wall, radii2, P2, V2, A2, g2, scratch, tol,
                        near):  # fmt: skip
    """:func:`wall_terms` with the many-body multipole solve of the copies at degree L
    (variant ``exact``): T(P) = 2^-k T2 of the image system, its forces folded back like A.

    scratch: :func:`hydro_plugin.kernel.near_field.scratch_size` (2^k n, L) numbers (it carries
    the warm start); tol: the solve's tolerance; near: the copies' near field
    (:func:`hydro_plugin.kernel.near_field.pack`). Returns corrected_terms' status for the image
    system; scratch[3] < 0 when the solve did not converge."""
    mirror(radii, P, V, wall, radii2, P2, V2)
    status = corrected_terms(rho, radii2, P2, V2, L, A2, g2, scratch, tol, near)
    if status >= 0:
        return status
    fold(wall, A2, g2, A, g)
    return -1
