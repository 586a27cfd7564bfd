"""The reduction shared by the reference and MuJoCo linearisations: ``q'' = K q + C q' + g u`` to H.

The driven sphere's row gives ``u`` in terms of ``x1''``; substituting it in the passive sphere's
and the compliant mass's rows leaves a two-degree-of-freedom system driven by ``x1''`` whose
response is ``X2 / X1 = X2' / X1'``. This is exactly the ratio ``G_{x2' <- u} / G_{x1' <- u}`` for
any input ``u`` that acts on the driven sphere's side only (``xi1`` itself, or the servo control,
whose dynamics cancel), computed without polynomial pole-zero cancellation. Entries that must
vanish by structure (the passive rows' dependence on the sphere positions, velocities, on ``xi1``
and, in the plane, on the other axis) are checked.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

#: Structural entries of the reduced passive rows must be below this, relative to the kept ones.
STRUCTURE_RTOL = 1e-6


def eliminate(
    K: np.ndarray,
    C: np.ndarray,
    g: np.ndarray,
    i_a: int,
    i_b: int,
    j_b: int,
    what: str,
) -> signal.TransferFunction:
    """``H = X_b / X_a`` of the linear dynamics ``q'' = K q + C q' + g u`` (module docstring).

    `i_a`, `i_b`: the driven and the passive sphere's coordinate along the mass axis; `j_b`: the
    compliant mass's coordinate. `u` must act on the driven side only.
    """
    if not abs(g[i_a]) > 1e-12 * np.abs(g).max():
        raise RuntimeError(f"{what}: the input does not move the driven sphere")
    r = g / g[i_a]
    Kh = K - np.outer(r, K[i_a])
    Ch = C - np.outer(r, C[i_a])
    rows = [i_b, j_b]
    others = [c for c in range(K.shape[1]) if c != j_b]
    for name, M, full in (("stiffness", Kh, K), ("damping", Ch, C)):
        kept = np.abs(M[rows, j_b]).max()
        tol = STRUCTURE_RTOL * max(kept, 1e-6 * np.abs(full).max(), 1e-300)
        residual = np.abs(M[np.ix_(rows, others)]).max()
        if residual > tol:
            raise RuntimeError(
                f"{what}: the passive sphere's linearised {name} depends on coordinates other "
                f"than the compliant mass ({residual:.3g} > {tol:.3g}); not a rest configuration "
                "or the axes do not decouple"
            )
    k12, k22 = Kh[i_b, j_b], Kh[j_b, j_b]
    c12, c22 = Ch[i_b, j_b], Ch[j_b, j_b]
    r1, r2 = r[i_b], r[j_b]
    # x_b'' = k12 s_b + c12 s_b' + r1 x_a'',  s_b'' = k22 s_b + c22 s_b' + r2 x_a''
    num = [r1, -r1 * c22 + r2 * c12, -r1 * k22 + r2 * k12]
    den = [1.0, -c22, -k22]
    return signal.TransferFunction(num, den)
