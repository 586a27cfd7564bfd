"""The ``exact`` variant in the kernel: a pair's tabulated converged coefficients, packed flat.

:mod:`hydro_plugin.exact.table` tabulates, once per radius ratio, the six coefficient functions
of two spheres over separation (the converged multipole solution; docs/exact.md). :func:`pack`
lays a pair's table out in one float64 array (so the engine plugin can keep it in its instance
buffer) and :func:`exact_blocks` evaluates it in the form of
:func:`hydro_plugin.kernel.coefficients.pair_blocks`: (phi, psi) of the self and coupling blocks
beyond the isolated added masses and their d-derivatives, held at contact inside R_i + R_j.

Layout: [swap, x0, h, eps_lo, eps_hi, n_int, lead (6), contact (6), near (6 x 6),
coef (6 x n_int x 4)]; swap = 1 when the table is that of R_j / (R_i + R_j) (the smaller sphere's
fraction serves both orders).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from hydro_plugin.exact import table as _table
from hydro_plugin.kernel.jit import kernel

_HEADER = 6
_evaluate = kernel(_table.evaluate)


@lru_cache(maxsize=32)
def _built(a_key: float, tol: float) -> _table.PairTable:
    return _table.build_table(a_key, tol=tol)


@lru_cache(maxsize=32)
def pack(R_i: float, R_j: float, tol: float) -> np.ndarray:
    """The packed table of the pair (R_i, R_j) at relative tolerance `tol`, read-only (built on
    first use in this process: about a second per radius ratio; then shared, since the Python
    API asks for it at every evaluation)."""
    a = R_i / (R_i + R_j)
    swap = a > 0.5
    t = _built(round(1.0 - a if swap else a, 12), float(tol))
    n_int = t.coef.shape[1]
    head = [float(swap), t.x0, t.h, t.eps_lo, t.eps_hi, float(n_int)]
    packed = np.concatenate(
        [head, t.lead, t.contact, np.ravel(t.near), np.ravel(t.coef)]
    ).astype(np.float64)
    packed.setflags(write=False)
    return packed


@kernel
def exact_blocks(packed, rho, R_i, R_j, d):
    """The 12 numbers of pair_blocks for the pair whose :func:`pack` is `packed`."""
    swap = packed[0] != 0.0
    x0, h, eps_lo, eps_hi = packed[1], packed[2], packed[3], packed[4]
    n_int = int(packed[5])
    lead = packed[_HEADER : _HEADER + 6]
    contact = packed[_HEADER + 6 : _HEADER + 12]
    near = packed[_HEADER + 12 : _HEADER + 48].reshape((6, 6))
    coef = packed[_HEADER + 48 : _HEADER + 48 + 24 * n_int].reshape((6, n_int, 4))
    if not swap:
        return _evaluate(lead, x0, h, coef, contact, near, eps_lo, eps_hi, rho, R_i, R_j, d)
    v = _evaluate(lead, x0, h, coef, contact, near, eps_lo, eps_hi, rho, R_j, R_i, d)
    return (v[1], v[0], v[2], v[4], v[3], v[5], v[7], v[6], v[8], v[10], v[9], v[11])
