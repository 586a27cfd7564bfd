"""Symbolic derivation of the reference's equations of motion (sympy), once per structure.

The Lagrangian ``L = T_fluid + T_mu - V`` of the package docstring is written in sympy, the
Euler-Lagrange equations ``M(q) q'' = f`` are derived from it and lambdified (``math`` backend);
:func:`compiled` caches the result per structure (line or plane, variant, which masses are
compliant), so parameters change without a new derivation.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from comparisons.reference.system import ReferenceSystem


@dataclass(frozen=True)
class _Compiled:
    """Lambdified pieces of the Euler-Lagrange equations for one system structure.

    Every function takes ``(X, V, S, SD, SDD, P)``: sphere positions and velocities (``2*dim``
    each), both displacements, rates and accelerations (2 each) and the parameter vector
    ``P = (rho, R1, R2, m1, m2, mu1, mu2, u1x, u1y, u2x, u2y, k1, k2, c1, c2)``.
    """

    dim: int
    compliant: tuple[int, ...]  # sphere indices (0, 1) with compliant masses
    mass_and_force: Callable  # -> [M (flat nq*nq), f (nq)]: M q'' = f
    gen_momentum_offset: Callable  # -> dL/dq' at q' = 0 (nq)
    sphere_momenta: Callable  # -> dL/dp_i' (2*dim)
    energy: Callable  # -> T_fluid + T_mu + V
    separation: Callable  # -> d


def _fluid_coefficients(rho, R1, R2, d, self_coeff):
    """Added-mass parts of ``M_i`` and the coupling ``N_x`` of Eq. 3 (``self_coeff`` = 3 there).

    The shell masses ``m_i`` are added by the caller.
    """
    r6 = R1**3 * R2**3
    M1 = sp.Rational(2, 3) * sp.pi * rho * R1**3 * (1 + self_coeff * r6 / d**6)
    M2 = sp.Rational(2, 3) * sp.pi * rho * R2**3 * (1 + self_coeff * r6 / d**6)
    Nx = 2 * sp.pi * rho * r6 / d**3
    return M1, M2, Nx


@functools.cache
def _compile(planar: bool, variant: str, compliant: tuple[int, ...]) -> _Compiled:
    """Derive ``M(q) q'' = f`` from ``L = T_fluid + T_mu - V`` for one structure (cached)."""
    dim = 2 if planar else 1
    rho, R1, R2, m1, m2, mu1, mu2 = sp.symbols("rho R1 R2 m1 m2 mu1 mu2", positive=True)
    u1x, u1y, u2x, u2y = sp.symbols("u1x u1y u2x u2y", real=True)
    k1, k2, c1, c2 = sp.symbols("k1 k2 c1 c2", nonnegative=True)
    P = [rho, R1, R2, m1, m2, mu1, mu2, u1x, u1y, u2x, u2y, k1, k2, c1, c2]
    mu = (mu1, mu2)
    k = (k1, k2)
    c = (c1, c2)
    S = list(sp.symbols("s1 s2", real=True))
    SD = list(sp.symbols("sd1 sd2", real=True))
    SDD = list(sp.symbols("sdd1 sdd2", real=True))

    # ``G``: geometric symbols through which L depends on the sphere positions, with their
    # exact gradients ``grad[g][j] = dg/dX_j`` (chain rule; empty on the line).
    G: list[sp.Symbol] = []
    grad: dict[sp.Symbol, list[sp.Expr]] = {}
    if planar:
        x1, y1, x2, y2 = sp.symbols("x1 y1 x2 y2", real=True)
        vx1, vy1, vx2, vy2 = sp.symbols("vx1 vy1 vx2 vy2", real=True)
        X = [x1, y1, x2, y2]
        V = [vx1, vy1, vx2, vy2]
        # d = sqrt((x2-x1)^2 + (y2-y1)^2) and theta = atan2(y2-y1, x2-x1), as symbols.
        d, th = sp.symbols("d theta", real=True)
        G = [d, th]
        ct, st = sp.cos(th), sp.sin(th)
        grad = {
            d: [-ct, -st, ct, st],
            th: [st / d, -ct / d, -st / d, ct / d],
        }
        # Eq. 11: body-frame velocities.
        xb = [ct * vx1 + st * vy1, ct * vx2 + st * vy2]
        yb = [-st * vx1 + ct * vy1, -st * vx2 + ct * vy2]
        M1x, M2x, Nx = _fluid_coefficients(rho, R1, R2, d, 3)
        y_coeff = 3 if variant == "paper" else sp.Rational(3, 4)
        M1y, M2y, _ = _fluid_coefficients(rho, R1, R2, d, y_coeff)
        Ny = Nx / 2
        # Eq. 12 = Eq. 3 along the line of centres + Eq. 9 across it (shell masses included).
        T_x = (m1 + M1x) * xb[0] ** 2 / 2 - Nx * xb[0] * xb[1] + (m2 + M2x) * xb[1] ** 2 / 2
        T_y = (m1 + M1y) * yb[0] ** 2 / 2 + Ny * yb[0] * yb[1] + (m2 + M2y) * yb[1] ** 2 / 2
        T_fluid = T_x + T_y
        # Eq. 15 generalized to an inertial axis u_i, written in the body frame.
        axes = ((u1x, u1y), (u2x, u2y))
        T_mu = 0
        for i in range(2):
            ux, uy = axes[i]
            ubx = ct * ux + st * uy
            uby = -st * ux + ct * uy
            T_mu += mu[i] * ((xb[i] + SD[i] * ubx) ** 2 + (yb[i] + SD[i] * uby) ** 2) / 2
        separation = d
    else:
        x1, x2 = sp.symbols("x1 x2", real=True)
        vx1, vx2 = sp.symbols("vx1 vx2", real=True)
        X = [x1, x2]
        V = [vx1, vx2]
        d = sp.Abs(x2 - x1)
        M1x, M2x, Nx = _fluid_coefficients(rho, R1, R2, d, 3)
        # Eq. 3 (shell masses included) and Eq. 5.
        T_fluid = (m1 + M1x) * vx1**2 / 2 - Nx * vx1 * vx2 + (m2 + M2x) * vx2**2 / 2
        T_mu = sum(mu[i] * (V[i] + SD[i]) ** 2 / 2 for i in range(2))
        separation = d

    V_spring = sum(k[i] * S[i] ** 2 / 2 for i in compliant)  # Eq. 7
    L = T_fluid + T_mu - V_spring

    def diff(expr, var):
        """Total partial derivative, through the geometric symbols for sphere positions."""
        out = sp.diff(expr, var)
        if var in X:
            j = X.index(var)
            out += sum(sp.diff(expr, g) * grad[g][j] for g in G)
        return out

    commanded = [i for i in range(2) if i not in compliant]
    q = X + [S[i] for i in compliant]
    qd = V + [SD[i] for i in compliant]
    Q = [0] * len(X) + [-c[i] * SD[i] for i in compliant]  # Rayleigh dissipation

    # Euler-Lagrange: d/dt(dL/dq'_a) - dL/dq_a = Q_a, with d/dt expanded by the chain rule
    # over the free coordinates and the commanded (time-dependent) displacements.
    p_gen = [sp.diff(L, v) for v in qd]
    mass = sp.Matrix([[sp.diff(pa, vb) for vb in qd] for pa in p_gen])
    force = []
    for a, pa in enumerate(p_gen):
        rhs = diff(L, q[a]) + Q[a]
        rhs -= sum(diff(pa, qb) * vb for qb, vb in zip(q, qd, strict=False))
        rhs -= sum(sp.diff(pa, S[i]) * SD[i] + sp.diff(pa, SD[i]) * SDD[i] for i in commanded)
        force.append(rhs)
    zero_qd = {v: 0 for v in qd}
    offset = [pa.subs(zero_qd) for pa in p_gen]
    sph_mom = p_gen[: len(X)]
    E = T_fluid + T_mu + V_spring

    args = [X, V, S, SD, SDD, P, G]

    def lam(exprs) -> Callable:
        raw = sp.lambdify(args, exprs, modules="math", cse=True)
        if not planar:
            return lambda X_, V_, S_, SD_, SDD_, P_: raw(X_, V_, S_, SD_, SDD_, P_, ())

        def evaluate(X_, V_, S_, SD_, SDD_, P_):
            dx, dy = X_[2] - X_[0], X_[3] - X_[1]
            return raw(X_, V_, S_, SD_, SDD_, P_, (math.hypot(dx, dy), math.atan2(dy, dx)))

        return evaluate

    return _Compiled(
        dim=dim,
        compliant=compliant,
        mass_and_force=lam([list(mass), force]),
        gen_momentum_offset=lam(offset),
        sphere_momenta=lam(sph_mom),
        energy=lam(E),
        separation=lam(separation),
    )


def compiled(system: ReferenceSystem) -> _Compiled:
    """The equations of `system`: derived with sympy for paper and lamb (cached per structure),
    evaluated numerically for any other coefficient functions (:mod:`.numeric`)."""
    compliant = tuple(i for i, sph in enumerate(system.spheres) if not sph.mass.commanded)
    if system.symbolic:
        return _compile(system.planar, system.variant, compliant)
    from comparisons.reference.numeric import numeric_compiled

    return numeric_compiled(system.planar, compliant, system.coefficient_functions)


def params(system: ReferenceSystem) -> list[float]:
    s1, s2 = system.spheres
    return [
        float(system.rho),
        float(s1.R),
        float(s2.R),
        float(s1.m),
        float(s2.m),
        float(s1.mass.mu),
        float(s2.mass.mu),
        float(s1.mass.axis[0]),
        float(s1.mass.axis[1]),
        float(s2.mass.axis[0]),
        float(s2.mass.axis[1]),
        float(s1.mass.k),
        float(s2.mass.k),
        float(s1.mass.c),
        float(s2.mass.c),
    ]
