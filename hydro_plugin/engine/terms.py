"""The fluid inertia A and velocity force g of one evaluation, with the instance's scratch.

:func:`free_terms`: no wall, the kernel's pair terms, or its many-body multipole solve at the
instance's degree L with the pairs' exact near field (variant ``exact``, three or more spheres;
``table`` is then the packed near field, kernel.near_field.pack); :func:`wall_terms_of`: the image
system of the instance's walls (pairwise or many-body). Both turn a kernel failure into the row
of the message that names it (the pair, the sphere and wall, or the degree), and check the
many-body solve's proximity warning (:func:`hydro_plugin.manybody_degree.proximity_rows`).
"""

from __future__ import annotations

from numba import njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import instance as I
from hydro_plugin.engine.model_checks import into_wall_row
from hydro_plugin.kernel import LAMB, PAPER, deepest_overlap, pair_terms, wall_terms
from hydro_plugin.kernel.exact import slowest_pair
from hydro_plugin.kernel.jit import inline
from hydro_plugin.kernel.manybody import SOLVE_TOL
from hydro_plugin.kernel.near_field import corrected_terms
from hydro_plugin.kernel.pairs import MAX_OVERLAP_FRACTION, lamb_pair_terms, paper_pair_terms
from hydro_plugin.kernel.walls import real_pair, wall_manybody_terms


@njit(**x.JIT)
def _warn_if_closer(buf, h, radii, P, count):
    """Warn once per mjData (mju_warning; the run goes on) when the many-body system of `count`
    spheres (radii, centres P; with walls the 2^k n copies) has a pair whose convergence rate
    lam = max_i xi_i/R_i (kernel.exact.slowest_pair, 1 at or inside contact) exceeds the rate
    stored at init, lam0 x 10^(1/(2L)) (manybody_degree.warning_rate): the error of A, the
    tolerance at qpos0 growing like (lam/lam0)^(2L), then exceeds 10 x the tolerance. The
    message names the pair with the largest rate (row manybody_degree.proximity_row)."""
    near = x.section(buf, h, I.S_PROXIMITY, 4)  # lam0, warning rate, first row, warned
    if near[3] != 0.0:
        return
    worst, wp, wq = slowest_pair(radii, P, count)
    if not worst > near[1]:
        return
    near[3] = 1.0
    x.warn(buf, h, int(near[2]) + _pair_row(h, wp, wq))


@inline
def _pair_row(h, wp, wq):
    """The index of the pair wp < wq of the many-body system (copy c of sphere s at c n + s) in
    a block of pair rows (manybody_degree.proximity_row)."""
    n = h[I.H_N]
    c, s, t = (wp // n) ^ (wq // n), wp % n, wq % n
    npair = n * (n - 1) // 2
    if s == t:  # a sphere and its image in the walls of c
        return (npair << h[I.H_WALL]) + (c - 1) * n + s
    i, j = min(s, t), max(s, t)  # sphere i and (the image in the walls of c of) sphere j
    return c * npair + i * (n - 1) - i * (i - 1) // 2 + j - i - 1


@njit(**x.JIT)
def _not_converged_row(buf, h, radii, P, count):
    """The message row of a many-body solve that did not converge, naming the pair of the
    system of `count` spheres (or copies) with the largest convergence rate: the block of rows
    after the proximity warnings (manybody_degree.proximity_rows)."""
    near = x.section(buf, h, I.S_PROXIMITY, 4)
    _, wp, wq = slowest_pair(radii, P, count)
    n, k = h[I.H_N], h[I.H_WALL]
    block = ((n * (n - 1) // 2) << k) + ((1 << k) - 1) * n
    return int(near[2]) + block + _pair_row(h, wp, wq)


@njit(**x.JIT)
def _into_wall(h, wall, radii, P):
    """The message row of the first sphere whose centre height above a wall (along the plane's
    normal, into the fluid) is below (1 - MAX_OVERLAP_FRACTION / 2) of its radius: passed into
    the wall by more than a soft contact's overlap, or behind it; else -1. (The image system is
    symmetric in the side, so its own overlap check would not see a sphere behind the wall.)"""
    n, k = h[I.H_N], h[I.H_WALL]
    for w in range(k):
        for s in range(n):
            height = 0.0
            for c in range(3):
                height += (P[3 * s + c] - wall[6 * w + c]) * wall[6 * w + 3 + c]
            if not height >= (1.0 - 0.5 * MAX_OVERLAP_FRACTION) * radii[s]:
                return into_wall_row(h, w, s)
    return -1


@njit(**x.JIT)
def wall_terms_of(d, buf, h, rho, radii, P, V, A, g, table):
    """kernel.wall_terms, or kernel.wall_manybody_terms at the instance's degree L (variant
    exact, three or more spheres and images), of the image system of the 2^k n copies in the
    instance's k walls, with its scratch; reports a failure and returns False."""
    n, nq, nv, nu = h[I.H_N], h[I.H_NQ], h[I.H_NV], h[I.H_NU]
    total = n << h[I.H_WALL]
    wall = x.section(buf, h, x.S_WALL, 6 * h[I.H_WALL])
    radii2 = x.section(buf, h, x.S_RADII2, total)
    P2 = x.section(buf, h, x.S_P2, 3 * total)
    V2 = x.section(buf, h, x.S_V2, 3 * total)
    A2 = x.block(buf, h, x.S_A2, 0, 3 * total, 3 * total)
    g2 = x.section(buf, h, x.S_G2, 3 * total)
    row = _into_wall(h, wall, radii, P)
    if row >= 0:
        x.fail(d, buf, h, row)
        return False
    converged = True
    if h[I.H_DEGREE] == 0:
        status = wall_terms(rho, h[I.H_VARIANT], radii, P, V, A, g, table, wall, radii2, P2, V2,
                            A2, g2)  # fmt: skip
    else:
        scratch = x.whole(buf, h, x.S_MANYBODY)
        scratch[3] = 0.0  # the kernel leaves the sweeps here, -1 when the solve failed
        status = wall_manybody_terms(rho, radii, P, V, h[I.H_DEGREE], A, g, wall, radii2, P2,
                                     V2, A2, g2, scratch, SOLVE_TOL, table)  # fmt: skip
        converged = scratch[3] >= 0.0
    npair = n * (n - 1) // 2
    for kind in range(2):
        if kind == 1:
            status = deepest_overlap(radii2, P2)
        if status >= 0 and (converged or kind == 1):
            real = real_pair(status, n, total)
            if real >= 0:
                x.fail(d, buf, h, nq + nv + nu + kind * npair + real)
            else:
                x.fail(d, buf, h, x.generic(h, x.G_WALL_OVERLAP if kind else x.G_WALL_COINCIDENT))
            return False
    if not converged:
        x.fail(d, buf, h, _not_converged_row(buf, h, radii2, P2, total))
        return False
    if h[I.H_DEGREE] != 0:
        _warn_if_closer(buf, h, radii2, P2, total)
    return True


@inline
def free_terms(buf, h, rho, radii, P, V, A, g, table):
    """A and g without a wall: kernel.pair_terms, or kernel.near_field.corrected_terms at the
    instance's degree L (variant exact, three or more spheres). The message row of a failure, or -1:
    coincident centres name their pair; a many-body solve that did not converge names the
    pair that overlaps too deep if one does, else the pair closest for L (_not_converged_row)."""
    base = h[I.H_NQ] + h[I.H_NV] + h[I.H_NU]
    if h[I.H_DEGREE] == 0:
        # the variant as a constant where it can be: the compiler then drops the others' code
        # from the loop over pairs
        variant = h[I.H_VARIANT]
        if variant == PAPER:
            status = paper_pair_terms(rho, radii, P, V, A, g, table)
        elif variant == LAMB:
            status = lamb_pair_terms(rho, radii, P, V, A, g, table)
        else:
            status = pair_terms(rho, variant, radii, P, V, A, g, table)
        return base + status if status >= 0 else -1
    scratch = x.whole(buf, h, x.S_MANYBODY)
    scratch[3] = 0.0  # the kernel leaves the sweeps here, -1 when the solve failed
    status = corrected_terms(rho, radii, P, V, h[I.H_DEGREE], A, g, scratch, SOLVE_TOL, table)
    if status < 0:
        _warn_if_closer(buf, h, radii, P, h[I.H_N])
        return -1
    if scratch[3] >= 0.0:
        return base + status
    overlap = deepest_overlap(radii, P)
    if overlap >= 0:
        n = h[I.H_N]
        return base + n * (n - 1) // 2 + overlap
    return _not_converged_row(buf, h, radii, P, h[I.H_N])
