"""Tables of a close pair's high-degree reduction, built at load (variant ``exact``, N >= 3).

A pair (i, j) at degree L misses the flow in its gap, which needs degrees of order
1/sqrt(gap): at contact the pair's response converges only algebraically in L, its response
to its own motion (the near field of :mod:`hydro_plugin.kernel.near_field`) and its response
to the other spheres' flow alike. :mod:`hydro_plugin.exact.close_pairs` shows the remedy: give
the pair the degrees L < n <= L_pair as well and eliminate them exactly. In the pair's frame
(sphere j at d z from sphere i) that adds to the degree-L system the Schur complement
C_m = M_lh (I - M_hh)^-1 M_hl of each azimuthal order m (close_pairs.pair_reduction), with
blocks i-to-i, i-to-j and j-to-j (j-to-i follows from the symmetry of D (I - M)).

In the global frame the kernel needs C(Q), Q = c_j - c_i, every step and its Q-derivative. C
is an operator between the spheres' harmonics that rotates with Q and is symmetric about it,
so each (n, n') block is a sum of the covariant operators

    O_N(Q): f -> the degree-n part of P_N(Q^ . r^) f,   N = |n - n'|, |n - n'| + 2, ..., n + n',

with P_N(Q^ . r^) = sum_M conj(Y_N^M(Q^)) Y_N^M(r^) (the addition theorem): C = sum_N t_N(d) O_N.
O_N is linear in the harmonics Y_N^M(Q^) = |Q|^(N+1) Y[N, M] (Y the kernel's irregular table,
:func:`hydro_plugin.kernel.manybody_tables.irregular_table`), with coefficients that depend on
the degrees only (:func:`covariant_entries`, Gaunt integrals by quadrature: Gauss-Legendre in
cos theta, uniform in the azimuth, exact for these polynomials). At Q = |Q| z, O_N keeps m and
multiplies it by lambda_N(n, n', m), so the t_N of a block solve
C_m(n, n') = sum_N t_N lambda_N(n, n', m), m = 0..min(n, n') (a square system).

The t_N are tabulated per ordered radius pair over the gap eps = d / (R_i + R_j) - 1 on nodes
uniform in x = log(eps + EPS0), as h = t_N s^p (s = 1 + eps, p = n + n' + 2 L + 4, the power at
which the i-to-i block falls off), by cubic splines; at and inside contact t_N is held at its
contact value. The reduction is switched off smoothly where it no longer matters: with
`drop` (:func:`drop_for`, a tenth of the declared tolerance), x_hi is the gap at which
every entry of C, weighted by an estimate of the size of the flows it meets
(:func:`_weighted_size`), is below drop, and C is multiplied by w = 1 - 3 z^2 + 2 z^3,
z = (x - x_hi + TAPER) / TAPER on the last TAPER of x (C^1, so the energy stays a smooth function
of the centres and the forces its exact derivative); beyond x_hi, C is zero. So the spheres of
a configuration where no pair is close pay nothing for it.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.interpolate import CubicSpline

from hydro_plugin.exact import multipole
from hydro_plugin.exact.blas_threads import single_blas_thread
from hydro_plugin.exact.close_pairs import pair_reduction
from hydro_plugin.exact.disk_cache import on_disk
from hydro_plugin.kernel.manybody_tables import table_size

#: Offset of the spline variable x = log(eps + EPS0): the nodes resolve gaps down to about it.
EPS0 = 1e-5
#: Node spacing in x.
STEP = 0.125
#: Width in x of the switch-off before x_hi (a factor e in the gap).
TAPER = 1.0


def drop_for(tol: float) -> float:
    """The size of C's entries (the system is of order one) below which the reduction is
    switched off, for a declared relative tolerance tol of A."""
    return 0.1 * tol
#: Header words of a packed table: [pieces, x0, h, x_hi].
TABLE_HEADER = 4


def pair_degree(L: int) -> int:
    """The degree L_pair to which a close pair's high degrees go (at contact, three spheres at
    L = 12: the reduction's error is 1.3e-6 with L_pair = 60, 3.9e-7 with 100, 2e-7 with 200)."""
    return max(100, 5 * L)


def _angular_tables(L: int) -> tuple[np.ndarray, np.ndarray]:
    """Azimuthal integrals F[ma, pa, mb, pb, M, pc] = int psi_c A_b A_a dphi and the norms
    int A_a^2 dphi, for the real basis A (Re x_nm -> w_m cos m phi, Im x_nm -> -2 sin m phi)
    and the parts psi of P_N(Q^ . r^) (Re Y_N^M(Q^) -> w_M cos M phi, Im -> 2 sin M phi)."""
    G = 8 * L + 8
    phi = 2.0 * np.pi * (np.arange(G) + 0.5) / G

    def parts(m: np.ndarray, sine_sign: float) -> np.ndarray:
        w = np.where(m == 0, 1.0, 2.0)[:, None]
        cos = w * np.cos(m[:, None] * phi)
        sin = sine_sign * 2.0 * np.sin(m[:, None] * phi)
        return np.stack([cos, sin], axis=1)  # (m, part, phi)

    basis = parts(np.arange(L + 1), -1.0)
    field = parts(np.arange(2 * L + 1), 1.0)
    scale = 2.0 * np.pi / G
    F = np.einsum("apg,bqg,crg->apbqcr", basis, basis, field) * scale
    norms = np.einsum("apg,apg->ap", basis, basis) * scale
    return F, norms


def _parts(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Orders m and parts (0 Re, 1 Im) of the 2 n + 1 real unknowns of degree n, in order."""
    m = [0] + [k for k in range(1, n + 1) for _ in (0, 1)]
    p = [0] + [q for _ in range(1, n + 1) for q in (0, 1)]
    return np.array(m), np.array(p)


def _unknowns(n: int, m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """unknown_index of (n, m, p), vectorized."""
    return np.where(m == 0, n * n - 1, n * n - 2 + 2 * m + p)


@lru_cache(maxsize=8)
@on_disk("covariant_entries")
def covariant_entries(L: int) -> tuple:
    """The degree-only data of the covariant form (module docstring), as float arrays:
    (N, lam0, lam1, fstart, groups, entries). Function f (one per (n, n', N), in the order n,
    n', N ascending) has degree N[f] and pair-frame factors lam0[f], lam1[f] (m = 0, 1); the
    functions of block (n, n') are fstart[(n-1) L + n'-1] .. fstart[(n-1) L + n']. The terms
    block[a, b] += t_f g Y^[t] of O_N (Y^ the unit-direction harmonics, t an index of the
    irregular table, imaginary parts offset by table_size(L)) are grouped by (a, b):
    groups (2, G) holds a K + b and the end of its terms, entries (3, E) the t, f and g of each
    term."""
    nq = 2 * L + 2
    x, w = np.polynomial.legendre.leggauss(nq)
    P = np.array([multipole.legendre_table(2 * L, xi, math.sqrt(1.0 - xi * xi)) for xi in x])
    F, norms_phi = _angular_tables(L)
    T = table_size(L)
    N_of, lam0, lam1, fstart = [], [], [], [0]
    rows, cols, tabs, funs, vals = [], [], [], [], []
    for n in range(1, L + 1):
        norm_theta = np.einsum("q,qm,qm->m", w, P[:, n, : n + 1], P[:, n, : n + 1])
        ma, pa = _parts(n)
        for n2 in range(1, L + 1):
            mb, pb = _parts(n2)
            a = np.broadcast_to(_unknowns(n, ma, pa)[:, None], (len(ma), len(mb))).ravel()
            b = np.broadcast_to(_unknowns(n2, mb, pb)[None, :], (len(ma), len(mb))).ravel()
            A_m, A_p = np.repeat(ma, len(mb)), np.repeat(pa, len(mb))
            B_m, B_p = np.tile(mb, len(ma)), np.tile(pb, len(ma))
            Ns = np.arange(abs(n - n2), n + n2 + 1, 2)
            f = len(N_of) + np.arange(len(Ns))[:, None]  # (N, 1): the functions of the block
            # theta[N, a, b, t] = int P_n^a P_N^c P_n'^b d cos / norm for the two orders
            # c = |a - b| (t = 0) and a + b (t = 1) that O_N's terms need, all N of the block
            am, bm = np.arange(n + 1)[:, None], np.arange(n2 + 1)[None, :]
            c = np.stack(np.broadcast_arrays(np.abs(am - bm), am + bm), axis=-1)
            ab = w[:, None, None] * P[:, n, : n + 1, None] * P[:, n2, None, : n2 + 1]
            theta = np.einsum("qab,qkabt->kabt", ab, P[:, Ns[:, None, None, None], c[None]])
            theta = theta / norm_theta[None, :, None, None]
            N_of.extend(Ns.tolist())
            lam0.extend(theta[:, 0, 0, 0].tolist())
            lam1.extend(theta[:, 1, 1, 0].tolist())
            N = Ns[:, None]
            for t, M, keep in ((0, np.abs(A_m - B_m), True), (1, A_m + B_m, A_m * B_m > 0)):
                for pc in (0, 1):
                    ok = keep & (M <= N) & ((M > 0) | (pc == 0))  # (N, unknown pairs)
                    k, u = np.nonzero(ok)
                    Mu, Au, Bu = M[u], A_m[u], B_m[u]
                    g = theta[k, Au, Bu, t] * F[Au, A_p[u], Bu, B_p[u], Mu, pc]
                    g = g / norms_phi[Au, A_p[u]]
                    sel = np.abs(g) > 1e-14
                    k, u = k[sel], u[sel]
                    rows.append(a[u]), cols.append(b[u]), vals.append(g[sel])
                    tabs.append(Mu[sel] + Ns[k] * (Ns[k] + 1) // 2 + pc * T)
                    funs.append(f[k, 0])
            fstart.append(len(N_of))
    K = L * (L + 2)
    rows, cols, tabs, funs, vals = (np.concatenate(v) for v in (rows, cols, tabs, funs, vals))
    order = np.argsort((rows * K + cols) * len(N_of) + funs, kind="stable")
    rc = (rows * K + cols)[order]
    first = np.flatnonzero(np.r_[True, rc[1:] != rc[:-1]])
    groups = np.array([rc[first], np.r_[first[1:], len(rc)]], dtype=float)
    entries = np.array([tabs[order], funs[order], vals[order]], dtype=float)
    return (np.array(N_of, dtype=float), np.array(lam0), np.array(lam1),
            np.array(fstart, dtype=float), groups, entries)  # fmt: skip


@lru_cache(maxsize=8)
def _block_inverses(L: int) -> tuple:
    """The inverses of lambda_N(n, n', m) (rows m = 0..min(n, n'), columns N), grouped by
    their size k = min(n, n') + 1: per k, (n - 1, n' - 1 of its blocks, the inverses stacked
    (blocks, k, k), the positions of their functions (blocks, k)); kept per degree (every
    table and point table of that degree uses them)."""
    N_of, lam0, _, fstart, _, _ = covariant_entries(L)
    nq = 2 * L + 2
    x, w = np.polynomial.legendre.leggauss(nq)
    P = np.array([multipole.legendre_table(2 * L, xi, math.sqrt(1.0 - xi * xi)) for xi in x])
    by_size: dict[int, list] = {}
    for n in range(1, L + 1):
        norm = np.einsum("q,qm,qm->m", w, P[:, n, : n + 1], P[:, n, : n + 1])
        for n2 in range(1, L + 1):
            k = min(n, n2) + 1
            f0 = int(fstart[(n - 1) * L + n2 - 1])
            lam = np.empty((k, k))
            for col in range(k):
                N = int(N_of[f0 + col])
                lam[:, col] = np.einsum("q,qm,q,qm->m", w, P[:, n, :k], P[:, N, 0], P[:, n2, :k])
            by_size.setdefault(k, []).append((n - 1, n2 - 1, np.linalg.inv(lam / norm[:k, None]),
                                              f0 + np.arange(k)))  # fmt: skip
    return tuple(
        (np.array([b[0] for b in blocks]), np.array([b[1] for b in blocks]),
         np.stack([b[2] for b in blocks]), np.stack([b[3] for b in blocks]))
        for blocks in by_size.values()
    )  # fmt: skip


def _pair_frame_functions(L: int, L_pair: int, R_i: float, R_j: float, d: float,
                          inverses: tuple) -> np.ndarray:  # fmt: skip
    """t_N at separation d for the three block types (ii, ij, jj): (3, F), from the pair-frame
    blocks C_m(n, n') (close_pairs.pair_reduction) of every m <= min(n, n')."""
    C = np.zeros((3, L + 1, L, L))  # [type, m, n - 1, n' - 1]
    for m in range(L + 1):
        Cm = pair_reduction(m, L, L_pair, R_i, R_j, d)
        n0 = max(1, m)
        k = L - n0 + 1
        for kind, (ra, ca) in enumerate(((0, 0), (0, 1), (1, 1))):
            C[kind, m, n0 - 1 :, n0 - 1 :] = Cm[ra * k : (ra + 1) * k, ca * k : (ca + 1) * k]
    out = np.empty((3, int(covariant_entries(L)[3][-1])))
    for n, n2, inv, where in inverses:
        c = C[:, : inv.shape[1], n, n2]  # (3, k, blocks)
        out[:, where] = np.einsum("bmk,tkb->tbm", inv, c)
    return out


def _weighted_size(L: int, L_pair: int, R_i: float, R_j: float, d: float) -> float:
    """max |C_m(n, n')| 2^-(n + n' - 2) over m, n, n': an estimate of what C adds to A. The
    flow that another sphere k brings to sphere i has degree-n coefficients of order
    (R_i / d_ik)^n <= 2^-n (equal radii touching), and C meets it on both sides. An estimate,
    not a bound (the translations' factorials are left out): used for the whole pair at once
    it meets every tolerance tests/test_close_pairs.py checks; used block by block it did not
    (docs/exact.md)."""
    out = 0.0
    for m in range(L + 1):
        C = np.abs(pair_reduction(m, L, L_pair, R_i, R_j, d))
        deg = np.arange(max(1, m), L + 1)
        deg = np.concatenate([deg, deg])
        out = max(out, float((C * 2.0 ** -(deg[:, None] + deg[None, :] - 2)).max()))
    return out


def _powers(L: int, fstart: np.ndarray) -> np.ndarray:
    """p of each function (module docstring): n + n' + 2 L + 4 for the functions of (n, n')."""
    p = np.empty(int(fstart[-1]))
    for blk in range(L * L):
        n, n2 = divmod(blk, L)
        p[int(fstart[blk]) : int(fstart[blk + 1])] = n + n2 + 2 + 2 * L + 4
    return p


@lru_cache(maxsize=256)
def reach(a: float, L: int, drop: float) -> float:
    """The gap eps_hi (over R_i + R_j) beyond which the reduction of the pair of radii
    (a, 1 - a) at degree L is off: the first of the gaps 1e-3 x 1.25^k at which
    :func:`_weighted_size` is below drop (found by doubling k, then bisection: it falls with
    the gap), at least e^(2 TAPER) EPS0, so that the switch-off fits."""
    return float(_reach(a, L, drop)[0])


@on_disk("reach")
@single_blas_thread()
def _reach(a: float, L: int, drop: float) -> np.ndarray:
    """:func:`reach` as a one-element array (what the disk cache keeps)."""

    def above(k: int) -> bool:
        return _weighted_size(L, pair_degree(L), a, 1.0 - a, 1.0 + 1e-3 * 1.25**k) >= drop

    lo, hi = -1, 0  # above(lo) holds (k = -1 by convention); above(hi) is to be found out
    while above(hi):
        lo, hi = hi, 2 * hi + 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if above(mid) else (lo, mid)
    return np.array([max(1e-3 * 1.25**hi, math.exp(2.0 * TAPER) * EPS0)])


def _scaled_functions(a: float, L: int, eps: np.ndarray) -> np.ndarray:
    """h = t_N s^p (3, F) of the pair of radii (a, 1 - a) at degree L at each gap of eps."""
    inverses = _block_inverses(L)
    p = _powers(L, covariant_entries(L)[3])
    return np.array([_pair_frame_functions(L, pair_degree(L), a, 1.0 - a, 1.0 + e, inverses)
                     * (1.0 + e) ** p for e in eps])  # fmt: skip


@lru_cache(maxsize=32)
@on_disk("reduction_table")
@single_blas_thread()
def reduction_table(a: float, L: int, drop: float) -> np.ndarray:
    """The packed table at degree L of the ordered pair of radii (a, 1 - a) (C depends on the
    radii over d only, so on a = R_i / (R_i + R_j) and s; read only): header
    [pieces, x0, h, x_hi], then the cubic pieces c0..c3 (highest power first, in x - x_k) of
    the 3 F functions (types ii, ij, jj, then f), pieces x 4 each. Built once per machine
    (half a second; then read from the table cache, :mod:`hydro_plugin.exact.disk_cache`)."""
    x0, x_hi = math.log(EPS0), math.log(reach(a, L, drop) + EPS0)
    pieces = max(8, math.ceil((x_hi - x0) / STEP))
    x = np.linspace(x0, x_hi, pieces + 1)
    eps = np.exp(x) - EPS0
    eps[0] = 0.0
    h = _scaled_functions(a, L, eps)  # (nodes, 3, F)
    spline = CubicSpline(x, h.reshape(len(x), -1), axis=0)
    coef = np.transpose(spline.c, (2, 1, 0))  # (3 F, pieces, 4)
    out = np.concatenate([[pieces, x0, (x_hi - x0) / pieces, x_hi], coef.ravel()])
    out.setflags(write=False)
    return out


@on_disk("point_table")
@single_blas_thread()
def point_table(a: float, L: int, drop: float, eps: float) -> np.ndarray:
    """A table of :func:`reduction_table`'s layout that holds the functions at the gap eps
    (held at contact) on one constant piece: exact there, and nowhere else, with no
    derivative. What A at one configuration needs (the degree's choice at qpos0, which
    evaluates A at many degrees): one gap's solves instead of a table's hundred."""
    x0, x_hi = math.log(EPS0), math.log(reach(a, L, drop) + EPS0)
    h = _scaled_functions(a, L, np.array([max(eps, 0.0)]))[0].ravel()
    coef = np.zeros((h.size, 1, 4))
    coef[:, 0, 3] = h
    out = np.concatenate([[1, x0, x_hi - x0, x_hi], coef.ravel()])
    out.setflags(write=False)
    return out
