"""The coupled solve in sphere space, for models with many dofs per sphere (issue 12).

The dense solve (W + J^T A J) q'' = r (r = f + G_q) costs nv^3/3 and forming J^T A J about
nv^2 3n. When W is M itself (RK4; Euler without implicit damping) MuJoCo's sparse factor of M
(``mj_solveM``) gives W^-1 cheaply, and the fluid's force tau = G_q - J^T A J q'' needs only the
centres' part y = A J q'' (Woodbury's identity): with u = J M^-1 r and S = J M^-1 J^T (3n x 3n),

    J q'' = u - S y,   y = A J q''   =>   (I + A S) y = A u,   tau = G_q - J^T y.

That is one sparse solve with nv right-hand sides' worth of work (3n + 1 of them), a 3n x 3n
product and LU solve, instead of nv x nv ones: exact in the same arithmetic sense as the dense
path (tests/test_fluid_forces.py compares them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel import lu_solve


@njit(**x.JIT)
def sphere_space_solve(m, d, buf, h, J, A, G_q, f, tau):
    """tau <- G_q - J^T y (module docstring). Returns False when I + A S is singular."""
    nv = h[I.H_NV]
    m3 = 3 * h[I.H_N]
    X = x.section(buf, h, x.S_X, m3 * nv).reshape((m3, nv))
    B = x.section(buf, h, x.S_B, m3 * m3).reshape((m3, m3))
    S = x.section(buf, h, x.S_SMAT, m3 * m3).reshape((m3, m3))
    rhs = x.section(buf, h, x.S_RHS, nv)
    xs = x.section(buf, h, x.S_ACC, nv)
    u = x.section(buf, h, x.S_U, m3)
    y = x.section(buf, h, x.S_Y, m3)
    piv = x.section(buf, h, x.S_PIVS, m3)
    for a in range(nv):
        rhs[a] = f[a] + G_q[a]
    capi.call_solve_m(
        h[x.F_SOLVEM], m, d, capi.voidptr(xs.ctypes.data), capi.voidptr(rhs.ctypes.data),
        np.int32(1),
    )  # fmt: skip
    capi.call_solve_m(
        h[x.F_SOLVEM], m, d, capi.voidptr(X.ctypes.data), capi.voidptr(J.ctypes.data),
        np.int32(m3),
    )  # fmt: skip
    # u = J M^-1 r and S = J M^-1 J^T, over J's nonzeros
    for r in range(m3):
        acc = 0.0
        for s in range(m3):
            S[r, s] = 0.0
        for a in range(nv):
            jra = J[r, a]
            if jra == 0.0:
                continue
            acc += jra * xs[a]
            for s in range(m3):
                S[r, s] += jra * X[s, a]
        u[r] = acc
    # B = I + A S, y = A u
    for r in range(m3):
        acc = 0.0
        for s in range(m3):
            acc += A[r, s] * u[s]
        y[r] = acc
        for c in range(m3):
            B[r, c] = 1.0 if r == c else 0.0
        for s in range(m3):
            ars = A[r, s]
            if ars == 0.0:
                continue
            for c in range(m3):
                B[r, c] += ars * S[s, c]
    if not lu_solve(B, y, piv):
        return False
    for a in range(nv):
        acc = 0.0
        for r in range(m3):
            acc += J[r, a] * y[r]
        tau[a] = G_q[a] - acc
    return True
