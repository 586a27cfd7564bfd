"""The ``exact`` variant in the kernel: a pair's tabulated converged coefficients, packed flat.

:mod:`hydro_plugin.exact.table` tabulates, once per radius ratio, the six coefficient functions
of two spheres over separation (the converged multipole solution; docs/exact.md). :func:`pack`
lays a pair's table out in one float64 array (so the engine plugin can keep it in its instance
buffer) and :func:`exact_blocks` evaluates it in the form of
:func:`hydro_plugin.kernel.coefficients.pair_blocks`: (phi, psi) of the self and coupling blocks
beyond the isolated added masses and their d-derivatives, held at contact inside R_i + R_j.

Layout: the table's own packed form (:attr:`hydro_plugin.exact.table.PairTable.packed`), then
one entry, swap = 1 when the table is that of R_j / (R_i + R_j) (the smaller sphere's fraction
serves both orders).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from hydro_plugin.exact import table as _table
from hydro_plugin.exact.coaxial import limit_ratio
from hydro_plugin.kernel.jit import kernel

_evaluate = kernel(_table.evaluate)


@cache  # one per radius ratio and tolerance a process meets: never rebuilt
def _built(a_key: float, tol: float) -> _table.PairTable:
    return _table.build_table(a_key, tol=tol)


@cache
def pack(R_i: float, R_j: float, tol: float) -> np.ndarray:
    """The packed table of the pair (R_i, R_j) at relative tolerance `tol`, read-only (built on
    first use, 1.5 s per radius ratio, then read from the table cache by later processes; kept
    in this process, since the Python API asks for it at every evaluation)."""
    a = R_i / (R_i + R_j)
    swap = a > 0.5
    t = _built(round(1.0 - a if swap else a, 12), float(tol))
    packed = np.append(t.packed, float(swap))
    packed.setflags(write=False)
    return packed


@kernel
def exact_blocks(packed, rho, R_i, R_j, d):
    """The 12 numbers of pair_blocks for the pair whose :func:`pack` is `packed`."""
    if packed[packed.shape[0] - 1] == 0.0:
        return _evaluate(packed, rho, R_i, R_j, d)
    v = _evaluate(packed, rho, R_j, R_i, d)
    return (v[1], v[0], v[2], v[4], v[3], v[5], v[7], v[6], v[8], v[10], v[9], v[11])


@kernel
def slowest_pair(radii, P, count):
    """(lam, p, q): the largest multipole convergence rate lam = max_i xi_i/R_i
    (:func:`hydro_plugin.exact.coaxial.limit_ratio`, 1 at or inside contact) over the pairs
    p < q of the first `count` spheres (radii, centres P (3 count)), and that pair (the first of
    equal ones); (0, -1, -1) for one sphere. The many-body solve's error grows like lam^(2L)."""
    worst, wp, wq = 0.0, -1, -1
    for p in range(count):
        for q in range(p + 1, count):
            d2 = 0.0
            for k in range(3):
                d2 += (P[3 * q + k] - P[3 * p + k]) ** 2
            lam = limit_ratio(radii[p], radii[q], math.sqrt(d2))
            if lam > worst:
                worst, wp, wq = lam, p, q
    return worst, wp, wq
