"""A close pair's high-degree reduction in the compiled many-body solve (variant ``exact``).

The method and the tables are :mod:`hydro_plugin.kernel.reduction_tables` (read it first): for a
pair (i < j) with Q = c_j - c_i, the degree-L system S X = X0 of
:mod:`hydro_plugin.kernel.manybody` gains -C(Q), C = sum_N t_N(d) O_N(Q) with blocks i-to-i,
i-to-j and j-to-j; j-to-i is D_j^-1 (C^{ij})^T D_i, as for the translation blocks. Here, with
u_f = t_f d^(N_f + 1) (so that O_N is linear in the kernel's irregular table Y of Q):

- :func:`functions` evaluates t and dt/dd of the pair's table at d (held at contact, zero past
  the table);
- :func:`fill` adds the three blocks;
- :func:`forces` gives d/dQ of x_i.D_i C^{ij} x_j + 1/2 x_i.D_i C^{ii} x_i +
  1/2 x_j.D_j C^{jj} x_j, the pair's share of 1/2 x.D (dS/dQ) x that gives dT/dQ (manybody's
  adjoint formula), and adds (dC/dt) x to y, as manybody does with (dM/dt) x.

Each entry of a block is a short sum over its terms (reduction_tables.covariant_entries: about
L/2 functions per entry), so a pair's blocks cost about 3/2 L K^2 multiply-adds, L/2 times a
translation block: the reduction is worth its cost only near contact, and is switched off
beyond (reduction_tables).

Packed data (:func:`hydro_plugin.kernel.near_field.pack` keeps it as its last part):
[L, F, G, E, pairs, start of each pair's table, N (F), p (F), lam0 (F), lam1 (F),
fstart (L^2 + 1), the groups' codes a K + b and ends (G each), the terms' table indices,
functions and values (E each), the tables].
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.reduction_tables import (
    EPS0,
    TABLE_HEADER,
    TAPER,
    covariant_entries,
    point_table,
    reach,
    reduction_table,
)
from hydro_plugin.kernel.reduction_tables import _powers as powers


@kernel
def function_count(L):
    """F, the functions t_N of one block type: sum over n, n' <= L of min(n, n') + 1."""
    F = 0
    for n in range(1, L + 1):
        for n2 in range(1, L + 1):
            F += min(n, n2) + 1
    return F


@kernel
def _shared(red):
    """Starts of N, p, lam0, lam1, fstart, the groups' codes and ends, the terms' table
    indices, functions and values in `red`."""
    L, F, G, E, P = int(red[0]), int(red[1]), int(red[2]), int(red[3]), int(red[4])
    o = 5 + P
    fs = o + 4 * F
    g0 = fs + L * L + 1
    e0 = g0 + 2 * G
    return o, o + F, o + 2 * F, o + 3 * F, fs, g0, g0 + G, e0, e0 + E, e0 + 2 * E


@kernel
def functions(red, pair, R_sum, d, t, dt):
    """t (3 F: types ii, ij, jj) and dt/dd of `pair` at distance d (units of R_sum); False
    (t untouched) when the pair has no table or d is past it."""
    start = int(red[5 + pair])
    if start < 0:
        return False
    pieces, x0, h, x_hi = red[start], red[start + 1], red[start + 2], red[start + 3]
    eps = d / R_sum - 1.0
    held = eps <= 0.0
    if held:
        eps = 0.0
    x = math.log(eps + EPS0)
    if x >= x_hi:
        return False
    F = int(red[1])
    op = _shared(red)[1]
    k = min(int((x - x0) / h), int(pieces) - 1)
    dx = x - (x0 + k * h)
    s = 1.0 + eps
    dx_dd = 0.0 if held else 1.0 / ((eps + EPS0) * R_sum)
    z = (x - x_hi + TAPER) / TAPER
    w, dw = 1.0, 0.0  # the switch-off and its d-derivative
    if z > 0.0:
        w = 1.0 - z * z * (3.0 - 2.0 * z)
        dw = -6.0 * z * (1.0 - z) / TAPER * dx_dd
    base = start + TABLE_HEADER
    for q in range(3 * F):
        c = base + (q * int(pieces) + k) * 4
        hv = ((red[c] * dx + red[c + 1]) * dx + red[c + 2]) * dx + red[c + 3]
        hd = (3.0 * red[c] * dx + 2.0 * red[c + 1]) * dx + red[c + 2]
        p = red[op + q % F]
        sp = s ** (-p)
        dt[q] = 0.0 if held else (hd * dx_dd - p * hv / (s * R_sum)) * sp * w + hv * sp * dw
        t[q] = hv * sp * w
    return True


@kernel
def to_u(red, d, t, dt, u, du):
    """u = t d^(N+1) and du/dd, per function and type."""
    F = int(red[1])
    oN = _shared(red)[0]
    for q in range(3 * F):
        N = red[oN + q % F]
        pw = d**N
        u[q] = t[q] * pw * d
        du[q] = dt[q] * pw * d + (N + 1.0) * t[q] * pw


@kernel
def fill(red, u, Y, Cii, Cij, Cjj):
    """Cii, Cij, Cjj (K x K) += the pair's blocks at the table Y of Q."""
    L, F, G = int(red[0]), int(red[1]), int(red[2])
    K = L * (L + 2)
    o = _shared(red)
    begin = 0
    for k in range(G):
        rc, end = int(red[o[5] + k]), int(red[o[6] + k])
        s_ii, s_ij, s_jj = 0.0, 0.0, 0.0
        for e in range(begin, end):
            f = int(red[o[8] + e])
            v = red[o[9] + e] * Y[int(red[o[7] + e])]
            s_ii += u[f] * v
            s_ij += u[F + f] * v
            s_jj += u[2 * F + f] * v
        begin = end
        r, c = rc // K, rc % K
        Cii[r, c] += s_ii
        Cij[r, c] += s_ij
        Cjj[r, c] += s_jj


@kernel
def forces(red, u, du, Y, dY, dYr, e0, e1, e2, vq, Dxi, xi, Dxj, xj, Dj, yi, yj):
    """The pair's reduction in the forces: returns (d/dQ_x, d/dQ_y, d/dQ_z) of
    Dxi.C^{ij} xj + 1/2 Dxi.C^{ii} xi + 1/2 Dxj.C^{jj} xj, and adds to y the rate
    yi += (dC^{ii}/dt) xi + (dC^{ij}/dt) xj, yj += (dC^{ji}/dt) xi + (dC^{jj}/dt) xj for
    dQ/dt = v (C^{ji} = D_j^-1 (C^{ij})^T D_i). (e0, e1, e2) = Q/|Q|; dY the gradient tables of
    Y, dYr = v . grad Y, vq = v . Q/|Q|; Dxi = D_i xi, Dxj = D_j xj, Dj = D_j."""
    L, F, G = int(red[0]), int(red[1]), int(red[2])
    K = L * (L + 2)
    o = _shared(red)
    gx, gy, gz, radial = 0.0, 0.0, 0.0, 0.0
    begin = 0
    for k in range(G):
        rc, end = int(red[o[5] + k]), int(red[o[6] + k])
        r, c = rc // K, rc % K
        w_ii, w_ij, w_jj = 0.5 * Dxi[r] * xi[c], Dxi[r] * xj[c], 0.5 * Dxj[r] * xj[c]
        c_ii, c_ij, c_jj = 0.0, 0.0, 0.0
        for e in range(begin, end):
            tb = int(red[o[7] + e])
            f = int(red[o[8] + e])
            g = red[o[9] + e]
            a = g * (u[f] * w_ii + u[F + f] * w_ij + u[2 * F + f] * w_jj)
            gx += a * dY[0, tb]
            gy += a * dY[1, tb]
            gz += a * dY[2, tb]
            gY = g * Y[tb]
            radial += gY * (du[f] * w_ii + du[F + f] * w_ij + du[2 * F + f] * w_jj)
            ang, rad = g * dYr[tb], vq * gY
            c_ii += u[f] * ang + du[f] * rad
            c_ij += u[F + f] * ang + du[F + f] * rad
            c_jj += u[2 * F + f] * ang + du[2 * F + f] * rad
        begin = end
        yi[r] += c_ii * xi[c] + c_ij * xj[c]
        yj[c] += c_ij * Dxi[r] / Dj[c]
        yj[r] += c_jj * xj[c]
    return gx + radial * e0, gy + radial * e1, gz + radial * e2


@kernel
def pair_frame_block(red, t, m, n, n2, kind):
    """C_m(n, n') of type `kind` (0 ii, 1 ij, 2 jj) in the pair's frame, m = 0 or 1, from t."""
    L, F = int(red[0]), int(red[1])
    o = _shared(red)
    lam = o[2] if m == 0 else o[3]
    blk = (n - 1) * L + n2 - 1
    acc = 0.0
    for f in range(int(red[o[4] + blk]), int(red[o[4] + blk + 1])):
        acc += t[kind * F + f] * red[lam + f]
    return acc


def pack(radii, L: int, drop: float, centres=None) -> np.ndarray:
    """The packed reduction data (module docstring) of spheres of `radii` at degree L, switched
    off where C is below `drop` (reduction_tables.drop_for): one table per ordered radius pair,
    built on first use in this process and then kept. With `centres` (n x 3), for A at that
    configuration only (the degree's choice at load), not for a run: the pairs within reach
    there get a table that holds their functions at their gap (reduction_tables.point_table),
    the others none."""
    radii = [float(R) for R in np.asarray(radii, dtype=float)]
    n = len(radii)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    keys = [round(radii[i] / (radii[i] + radii[j]), 12) for i, j in pairs]
    used, gaps = [True] * len(pairs), [None] * len(pairs)
    if centres is not None:
        for p, (i, j) in enumerate(pairs):
            gap = np.linalg.norm(np.subtract(centres[j], centres[i])) / (radii[i] + radii[j]) - 1
            used[p], gaps[p] = gap < reach(keys[p], L, drop), float(gap)
    if not any(used):  # nothing to reduce: no shared data either (functions() reads none)
        return np.concatenate([[L, function_count(L), 0, 0, len(pairs)], [-1.0] * len(pairs)])
    N_of, lam0, lam1, fstart, groups, entries = covariant_entries(L)
    F, G, E = len(N_of), groups.shape[1], entries.shape[1]
    shared = np.concatenate([N_of, powers(L, fstart), lam0, lam1, fstart, groups.ravel(),
                             entries.ravel()])  # fmt: skip
    offset = 5 + len(pairs) + shared.size
    starts, body, seen = [], [], {}
    for key, use, gap in zip(keys, used, gaps, strict=True):
        if not use:
            starts.append(-1)
            continue
        if (key, gap) not in seen:
            table = reduction_table(key, L, drop) if gap is None else point_table(key, L, drop, gap)
            seen[key, gap] = offset
            body.append(table)
            offset += table.size
        starts.append(seen[key, gap])
    return np.concatenate([[L, F, G, E, len(pairs)], starts, shared, *body])
