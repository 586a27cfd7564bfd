"""Independent reference dynamics of two hydrodynamically coupled spheres (Dear, Kelly, Choset).

This module derives the full Euler-Lagrange equations of the paper's Lagrangian symbolically
(sympy), lambdifies them once per system *structure* and integrates them with scipy's DOP853.
It deliberately shares nothing with the MuJoCo model (``hydro_plugin``, ``mjcf``) except the
input objects of :mod:`comparisons.inputs`, so the two can be compared on identical commands.

Model (equation numbers are the paper's)
----------------------------------------
Sphere ``i`` (``i = 1, 2``) has radius ``R_i``, shell mass ``m_i`` and centre ``p_i``; the fluid
has density ``rho``. With the separation ``d`` the fluid kinetic energy along the line of
centres is (Eq. 3)::

    T_x(d, a1, a2) = 1/2 M1 a1^2 - N_x a1 a2 + 1/2 M2 a2^2,
    M_i = m_i + (2/3) pi rho R_i^3 (1 + 3 R1^3 R2^3 / d^6),   N_x = 2 pi rho R1^3 R2^3 / d^3,

and across it (Eq. 9)::

    T_y(d, b1, b2) = 1/2 M1' b1^2 + N_y b1 b2 + 1/2 M2' b2^2,   N_y = N_x / 2,

with ``M_i' = M_i`` in the default variant ``"paper"`` (as the paper states below Eq. 9) and,
in the variant ``"lamb"``, the self term ``(1 + (3/4) R1^3 R2^3 / d^6)`` instead of
``(1 + 3 R1^3 R2^3 / d^6)`` (Lamb's coefficient for transverse motion). The variant only
enters ``T_y``, so it has no effect on line systems.

* Line model (``planar=False``): ``p_i = x_i``, ``d = |x2 - x1|``, ``T = T_x(d, x1', x2')``.
* Planar model (``planar=True``): ``p_i = (x_i, y_i)``, ``d = sqrt((x2-x1)^2 + (y2-y1)^2)``,
  ``theta = atan2(y2 - y1, x2 - x1)`` (direction from sphere 1 to sphere 2), body-frame
  velocities (Eq. 11) ``xb_i' = cos(theta) x_i' + sin(theta) y_i'``,
  ``yb_i' = -sin(theta) x_i' + cos(theta) y_i'`` and (Eq. 12)
  ``T^b = T_x(d, xb1', xb2') + T_y(d, yb1', yb2')``. The derivation is done in this form.

Internal masses: sphere ``i`` carries a point mass ``mu_i`` on a slider along a fixed
*inertial* unit axis ``u_i``, displaced ``s_i`` from the sphere centre (positive along ``u_i``).
Its kinetic energy is ``1/2 mu_i |p_i' + s_i' u_i|^2`` -- Eq. 5 on the line and, written in the
body frame with ``u = (1, 0)``, exactly Eq. 15 (the body components of ``u`` are
``(cos theta, -sin theta)``); ``u = (0, 1)`` is the paper's ``eta`` of Sec. III.A. In the planar
model the term is derived in the body frame, ``1/2 mu_i ((xb_i' + s_i' ub_x)^2 +
(yb_i' + s_i' ub_y)^2)`` with ``ub = (cos th u_x + sin th u_y, -sin th u_x + cos th u_y)``.
A mass is either *commanded* (``s_i(t)`` and its derivatives are prescribed by an
:class:`~comparisons.inputs.Input` and are not state) or *compliant* (``s_i`` is a state
variable with spring potential ``V = 1/2 k_i s_i^2``, Eq. 7, and Rayleigh dissipation
``1/2 c_i s_i'^2``, i.e. the generalized force ``-c_i s_i'`` on that coordinate).

The Lagrangian is ``L = T_fluid + T_mu - V`` (Eq. 7, or Eq. 12 + Eq. 15 generalized). The free
coordinates are the sphere positions and the compliant displacements.

State layout
------------
``state = [q, q']`` with ``q = (x1, x2)`` on the line or ``(x1, y1, x2, y2)`` in the plane,
followed by the compliant displacements ``s_i`` in sphere order; ``q'`` has the same order.

Initial conditions
------------------
:func:`initial_state` starts every sphere with zero generalized momentum ``dL/dp_i' = 0``.
Far apart this is the mechanical connection of Eq. 6, so sphere ``i`` then oscillates about
``p_i(0) + a_i s_i(0) u_i`` (``a_i = mu_i / (mu_i + M_i)``), not about ``p_i(0)``: in the Fig. 2
case the mean initial separation is 7.55, not 8, and the spheres touch at t = 78.47.

Units are whatever consistent set the caller uses (the paper's are unitless; its Fig. 2 uses
``rho = 1``, ``R = 2``, ``mu = 5``). Times in seconds, angles in radians.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from comparisons.inputs import Input, Switched

__all__ = [
    "InternalMass",
    "ReferenceSolution",
    "ReferenceSystem",
    "Sphere",
    "energy",
    "initial_state",
    "integrate",
    "momentum",
    "sphere_momenta",
]

VARIANTS = ("paper", "lamb")
_MAX_RTOL = 1e-10
_UNIT_TOL = 1e-12


# --------------------------------------------------------------------------------------------
# Public data types
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InternalMass:
    """The internal mass of one sphere (Eq. 5 / Eq. 15, spring of Eq. 7).

    ``mu``: the point mass. ``axis``: the fixed inertial unit direction of its slider (must be
    ``(1, 0)`` in line systems). ``input``: the commanded displacement ``s(t)`` from the sphere
    centre; ``None`` makes the mass compliant, held by a spring of stiffness ``k`` (Eq. 7) with
    viscous damping ``c``. ``k`` and ``c`` must be zero for a commanded mass.
    """

    mu: float
    axis: tuple[float, float] = (1.0, 0.0)
    input: Input | None = None
    k: float = 0.0
    c: float = 0.0

    @property
    def commanded(self) -> bool:
        """True when ``s(t)`` is prescribed by ``input``."""
        return self.input is not None


@dataclass(frozen=True)
class Sphere:
    """A rigid hollow sphere: radius ``R``, shell mass ``m`` and its internal mass."""

    R: float
    m: float
    mass: InternalMass


@dataclass(frozen=True)
class ReferenceSystem:
    """Two spheres in an ideal fluid of density ``rho``.

    ``planar=False``: line model (Eq. 3 + Eq. 5 + Eq. 7). ``planar=True``: planar model
    (Eq. 12 + Eq. 15 generalized to any inertial axis). ``variant``: ``"paper"`` (the ``M_i`` of
    Eq. 3 in ``T_y`` too) or ``"lamb"`` (self term ``1 + (3/4) R1^3 R2^3/d^6`` in ``T_y``).
    """

    rho: float
    spheres: tuple[Sphere, Sphere]
    planar: bool
    variant: str = "paper"

    def __post_init__(self) -> None:
        _validate_system(self)

    @property
    def dim(self) -> int:
        """Spatial dimension of a sphere position: 1 (line) or 2 (planar)."""
        return 2 if self.planar else 1


@dataclass
class ReferenceSolution:
    """Samples of a reference run.

    ``p``, ``v``: sphere centres and velocities, shape ``(n, 2, dim)``. ``s``, ``s_dot``: the
    internal-mass displacements and rates, shape ``(n, 2)`` (commanded ones evaluated from their
    input). ``contact_time``: the time the spheres touched (``d = R1 + R2``) if they did; the
    integration stops there and only the requested times before it are returned.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    contact_time: float | None


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _finite(value: float, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def _validate_system(system: ReferenceSystem) -> None:
    if _finite(system.rho, "ReferenceSystem.rho") <= 0.0:
        raise ValueError(f"ReferenceSystem.rho must be positive, got {system.rho!r}")
    if system.variant not in VARIANTS:
        raise ValueError(
            f"ReferenceSystem.variant must be one of {VARIANTS}, got {system.variant!r}"
        )
    if not isinstance(system.planar, bool):
        raise TypeError(f"ReferenceSystem.planar must be a bool, got {system.planar!r}")
    if not isinstance(system.spheres, tuple) or len(system.spheres) != 2:
        raise TypeError("ReferenceSystem.spheres must be a tuple of exactly two Sphere")
    for i, sph in enumerate(system.spheres, start=1):
        where = f"spheres[{i - 1}] (sphere {i})"
        if not isinstance(sph, Sphere):
            raise TypeError(f"{where} must be a Sphere, got {type(sph).__name__}")
        if _finite(sph.R, f"{where}.R") <= 0.0:
            raise ValueError(f"{where}.R must be positive, got {sph.R!r}")
        if _finite(sph.m, f"{where}.m") < 0.0:
            raise ValueError(f"{where}.m (shell mass) must be non-negative, got {sph.m!r}")
        im = sph.mass
        if not isinstance(im, InternalMass):
            raise TypeError(f"{where}.mass must be an InternalMass, got {type(im).__name__}")
        if _finite(im.mu, f"{where}.mass.mu") < 0.0:
            raise ValueError(f"{where}.mass.mu must be non-negative, got {im.mu!r}")
        if len(im.axis) != 2:
            raise ValueError(f"{where}.mass.axis must have two components, got {im.axis!r}")
        ax = (
            _finite(im.axis[0], f"{where}.mass.axis[0]"),
            _finite(im.axis[1], f"{where}.mass.axis[1]"),
        )
        if abs(math.hypot(*ax) - 1.0) > _UNIT_TOL:
            raise ValueError(f"{where}.mass.axis must be a unit vector, got {im.axis!r}")
        if not system.planar and ax != (1.0, 0.0):
            raise ValueError(
                f"{where}.mass.axis must be (1.0, 0.0) in a line system, got {im.axis!r}"
            )
        k = _finite(im.k, f"{where}.mass.k")
        c = _finite(im.c, f"{where}.mass.c")
        if im.input is not None:
            if not isinstance(im.input, Input):
                raise TypeError(
                    f"{where}.mass.input must provide value/rate/accel, got {im.input!r}"
                )
            if k != 0.0 or c != 0.0:
                raise ValueError(
                    f"{where}.mass.k and .c apply to compliant masses only (input is None); "
                    f"got k={im.k!r}, c={im.c!r} with a commanded input"
                )
        else:
            if k < 0.0:
                raise ValueError(f"{where}.mass.k (spring stiffness) must be >= 0, got {im.k!r}")
            if c < 0.0:
                raise ValueError(f"{where}.mass.c (damping) must be >= 0, got {im.c!r}")
            if im.mu <= 0.0:
                raise ValueError(
                    f"{where}.mass.mu must be positive for a compliant mass, got {im.mu!r}"
                )


# --------------------------------------------------------------------------------------------
# Symbolic derivation (once per structure)
# --------------------------------------------------------------------------------------------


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


def _compiled(system: ReferenceSystem) -> _Compiled:
    compliant = tuple(i for i, sph in enumerate(system.spheres) if not sph.mass.commanded)
    return _compile(system.planar, system.variant, compliant)


def _params(system: ReferenceSystem) -> list[float]:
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


# --------------------------------------------------------------------------------------------
# Numerical helpers
# --------------------------------------------------------------------------------------------


class _Model:
    """Numerical evaluation of one system's equations (state layout: module docstring)."""

    def __init__(self, system: ReferenceSystem) -> None:
        self.system = system
        self.c = _compiled(system)
        self.P = _params(system)
        self.dim = system.dim
        self.npos = 2 * self.dim
        self.nq = self.npos + len(self.c.compliant)
        self.inputs = [sph.mass.input for sph in system.spheres]
        self.contact = float(system.spheres[0].R + system.spheres[1].R)

    def split(self, t: float, y: np.ndarray, rates: Sequence[float] | None = None):
        """(X, V, S, SD, SDD) lists from a state; commanded entries from the inputs at t."""
        npos, nq = self.npos, self.nq
        X = [float(v) for v in y[:npos]]
        V = [float(v) for v in y[nq : nq + npos]]
        S = [0.0, 0.0]
        SD = [0.0, 0.0]
        SDD = [0.0, 0.0]
        for i, inp in enumerate(self.inputs):
            if inp is not None:
                S[i] = inp.value(t)
                SD[i] = inp.rate(t) if rates is None else rates[i]
                SDD[i] = inp.accel(t)
        for j, i in enumerate(self.c.compliant):
            S[i] = float(y[npos + j])
            SD[i] = float(y[nq + npos + j])
        return X, V, S, SD, SDD

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(y)):
            raise ValueError(f"non-finite state during integration at t = {float(t)!r}")
        X, V, S, SD, SDD = self.split(t, y)
        mflat, f = self.c.mass_and_force(X, V, S, SD, SDD, self.P)
        nq = self.nq
        acc = np.linalg.solve(np.array(mflat, dtype=float).reshape(nq, nq), np.array(f))
        if not np.all(np.isfinite(acc)):
            raise ValueError(f"non-finite acceleration during integration at t = {float(t)!r}")
        out = np.empty(2 * nq)
        out[:nq] = y[nq:]
        out[nq:] = acc
        return out

    def mass_matrix(self, t: float, y: np.ndarray) -> np.ndarray:
        X, V, S, SD, SDD = self.split(t, y)
        mflat, _ = self.c.mass_and_force(X, V, S, SD, SDD, self.P)
        return np.array(mflat, dtype=float).reshape(self.nq, self.nq)

    def offset(self, t: float, y: np.ndarray, rates: Sequence[float] | None = None) -> np.ndarray:
        X, V, S, SD, SDD = self.split(t, y, rates)
        return np.array(self.c.gen_momentum_offset(X, V, S, SD, SDD, self.P), dtype=float)

    def separation(self, y: np.ndarray) -> float:
        X = [float(v) for v in y[: self.npos]]
        return float(self.c.separation(X, X, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], self.P))


def _check_p0(system: ReferenceSystem, p0) -> np.ndarray:
    dim = system.dim
    if p0 is None:
        p0 = [[-4.0], [4.0]] if dim == 1 else [[-4.0, -4.0], [4.0, 4.0]]
    try:
        arr = np.asarray(p0, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"p0 must be numeric with 2*{dim} entries, got {p0!r}") from exc
    if arr.size != 2 * dim:
        raise ValueError(
            f"p0 must hold two sphere centres of dimension {dim} ({2 * dim} numbers), "
            f"got shape {arr.shape}"
        )
    arr = arr.reshape(2, dim)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"p0 must be finite, got {p0!r}")
    return arr


def _check_overlap(model: _Model, y: np.ndarray, what: str) -> None:
    d = model.separation(y)
    if not d > model.contact:
        raise ValueError(
            f"{what}: spheres overlap or touch (separation d = {d!r} <= R1 + R2 = "
            f"{model.contact!r})"
        )


def initial_state(
    system: ReferenceSystem,
    p0=None,
    t0: float = 0.0,
    *,
    compliant_s0: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """The ODE state at ``t0`` (layout in the module docstring).

    Sphere centres at ``p0`` (default ``x = (-4, 4)`` on the line, ``(-4, -4), (4, 4)`` in the
    plane); commanded masses at their input's value moving at its rate (not state); compliant
    masses at rest at ``compliant_s0`` (default 0; entries of commanded spheres must be 0).
    The sphere velocities make each sphere's generalized momentum ``dL/dp_i'`` vanish, a linear
    solve with the velocity block of the kinetic-energy Hessian (Eqs. 3/12 + 5/15).
    """
    t0 = _finite(t0, "t0")
    model = _Model(system)
    pos = _check_p0(system, p0)
    if len(compliant_s0) != 2:
        raise ValueError(f"compliant_s0 must have two entries, got {compliant_s0!r}")
    for i, val in enumerate(compliant_s0):
        _finite(val, f"compliant_s0[{i}]")
        if system.spheres[i].mass.commanded and val != 0.0:
            raise ValueError(
                f"compliant_s0[{i}] must be 0 because sphere {i + 1}'s mass is commanded "
                f"(its displacement comes from its input), got {val!r}"
            )
    nq, npos = model.nq, model.npos
    y = np.zeros(2 * nq)
    y[:npos] = pos.ravel()
    for j, i in enumerate(model.c.compliant):
        y[npos + j] = float(compliant_s0[i])
    _check_overlap(model, y, "initial state")
    # dL/dq' = M q' + offset; solve the sphere rows for the sphere velocities with the
    # compliant velocities at zero.
    mass = model.mass_matrix(t0, y)
    off = model.offset(t0, y)
    y[nq : nq + npos] = np.linalg.solve(mass[:npos, :npos], -off[:npos])
    return y


# --------------------------------------------------------------------------------------------
# Input switches: generalized momenta are continuous where a commanded rate jumps
# --------------------------------------------------------------------------------------------


def _switch_times(inp: Input | None) -> list[float]:
    if isinstance(inp, Switched):
        return [float(inp.t_switch), *_switch_times(inp.first), *_switch_times(inp.second)]
    return []


def _left_limit(inp: Input, t: float, attr: str) -> float:
    """``value``/``rate`` of ``inp`` as t is approached from below (``Switched`` aware)."""
    if isinstance(inp, Switched):
        return _left_limit(inp.first if t <= inp.t_switch else inp.second, t, attr)
    return float(getattr(inp, attr)(t))


def _apply_switch(model: _Model, t: float, y: np.ndarray) -> np.ndarray:
    """Carry the state across ``t`` where a commanded rate may jump.

    The forces ``dL/dq`` stay bounded while ``s''`` has a delta, so the generalized momenta of
    the free coordinates ``dL/dq' = M q' + offset(s')`` are continuous: solve for the new ``q'``.
    A jump of a commanded *position* would need an infinite rate and is rejected.
    """
    left_rates = [0.0, 0.0]
    right_rates = [0.0, 0.0]
    for i, inp in enumerate(model.inputs):
        if inp is None:
            continue
        left_v, right_v = _left_limit(inp, t, "value"), float(inp.value(t))
        if abs(left_v - right_v) > 1e-12 * max(1.0, abs(left_v)):
            raise ValueError(
                f"spheres[{i}].mass.input jumps in position at t = {t!r} "
                f"({left_v!r} -> {right_v!r}); use a position-continuous switch "
                "(inputs.continuous_switch)"
            )
        left_rates[i] = _left_limit(inp, t, "rate")
        right_rates[i] = float(inp.rate(t))
    if left_rates == right_rates:
        return y
    nq = model.nq
    mass = model.mass_matrix(t, y)
    momentum_gen = mass @ y[nq:] + model.offset(t, y, left_rates)
    out = y.copy()
    out[nq:] = np.linalg.solve(mass, momentum_gen - model.offset(t, y, right_rates))
    return out


# --------------------------------------------------------------------------------------------
# Integration
# --------------------------------------------------------------------------------------------


def integrate(
    system: ReferenceSystem,
    t_eval,
    state0: np.ndarray | None = None,
    p0=None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> ReferenceSolution:
    """Integrate the Euler-Lagrange equations of ``L = T_fluid + T_mu - V`` with DOP853.

    ``t_eval``: strictly increasing sample times; the run starts at ``t_eval[0]`` from
    ``state0`` (layout in the module docstring) or, when it is ``None``, from
    :func:`initial_state` at ``p0``. ``rtol`` may not exceed 1e-10. Integration stops at
    contact (``d = R1 + R2``, a terminal event) and returns only the samples before it.
    Switch times of :class:`~comparisons.inputs.Switched` inputs are integration breakpoints
    across which the free generalized momenta are conserved.
    """
    rtol = _finite(rtol, "rtol")
    atol = _finite(atol, "atol")
    if not 0.0 < rtol <= _MAX_RTOL:
        raise ValueError(f"rtol must be in (0, {_MAX_RTOL}] for the reference, got {rtol!r}")
    if not atol > 0.0:
        raise ValueError(f"atol must be positive, got {atol!r}")
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2:
        raise ValueError(f"t_eval must be a 1-D array of at least 2 times, got {t_eval.shape}")
    if not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval must be finite")
    if not np.all(np.diff(t_eval) > 0.0):
        raise ValueError("t_eval must be strictly increasing")
    model = _Model(system)
    t0, t_end = float(t_eval[0]), float(t_eval[-1])
    if state0 is None:
        y = initial_state(system, p0, t0)
    else:
        if p0 is not None:
            raise ValueError("pass either state0 or p0, not both")
        y = np.array(state0, dtype=float).ravel()
        if y.size != 2 * model.nq:
            raise ValueError(f"state0 must have {2 * model.nq} entries, got {y.size}")
        if not np.all(np.isfinite(y)):
            raise ValueError("state0 must be finite")
        _check_overlap(model, y, "state0")

    breaks = sorted({b for inp in model.inputs for b in _switch_times(inp) if t0 < b <= t_end})
    bounds = [t0, *breaks]
    if bounds[-1] < t_end:
        bounds.append(t_end)
        ends_with_switch = False
    else:
        ends_with_switch = True

    def contact(t, yy):
        return model.separation(yy) - model.contact

    contact.terminal = True
    contact.direction = -1

    times: list[np.ndarray] = []
    states: list[np.ndarray] = []
    contact_time: float | None = None
    for seg, (a, b) in enumerate(itertools.pairwise(bounds)):
        last = seg == len(bounds) - 2
        if seg > 0:
            y = _apply_switch(model, a, y)
        if last and not ends_with_switch:
            mask = (t_eval >= a) & (t_eval <= b)
        else:
            mask = (t_eval >= a) & (t_eval < b)
        seg_t = t_eval[mask]
        extra_end = seg_t.size == 0 or seg_t[-1] != b  # need the end state to continue
        if extra_end:
            seg_t = np.append(seg_t, b)
        res = solve_ivp(
            model.rhs,
            (a, b),
            y,
            method="DOP853",
            t_eval=seg_t,
            rtol=rtol,
            atol=atol,
            events=contact,
        )
        if res.status == -1:
            raise RuntimeError(f"DOP853 failed on [{a}, {b}]: {res.message}")
        seg_y = res.y.T
        if res.status == 1:
            contact_time = float(res.t_events[0][0])
            times.append(res.t)
            states.append(seg_y)
            break
        y = seg_y[-1].copy()
        keep = res.t.size - 1 if extra_end else res.t.size
        times.append(res.t[:keep])
        states.append(seg_y[:keep])
    if contact_time is None and ends_with_switch:
        y = _apply_switch(model, t_end, y)
        times.append(np.array([t_end]))
        states.append(y[None, :])

    t_all = np.concatenate(times)
    y_all = np.concatenate(states, axis=0) if states else np.empty((0, 2 * model.nq))
    return _solution(model, t_all, y_all, contact_time)


def _solution(model: _Model, t: np.ndarray, y: np.ndarray, contact_time) -> ReferenceSolution:
    n = t.size
    dim, npos, nq = model.dim, model.npos, model.nq
    p = y[:, :npos].reshape(n, 2, dim)
    v = y[:, nq : nq + npos].reshape(n, 2, dim)
    s = np.zeros((n, 2))
    s_dot = np.zeros((n, 2))
    for i, inp in enumerate(model.inputs):
        if inp is not None:
            s[:, i] = [inp.value(float(tt)) for tt in t]
            s_dot[:, i] = [inp.rate(float(tt)) for tt in t]
    for j, i in enumerate(model.c.compliant):
        s[:, i] = y[:, npos + j]
        s_dot[:, i] = y[:, nq + npos + j]
    return ReferenceSolution(t=t, p=p, v=v, s=s, s_dot=s_dot, contact_time=contact_time)


# --------------------------------------------------------------------------------------------
# Invariants
# --------------------------------------------------------------------------------------------


def _per_sample(system: ReferenceSystem, sol: ReferenceSolution, fn: Callable) -> list:
    n = sol.t.size
    npos = 2 * system.dim
    X = np.asarray(sol.p, dtype=float).reshape(n, npos)
    V = np.asarray(sol.v, dtype=float).reshape(n, npos)
    P = _params(system)
    zero = [0.0, 0.0]
    return [
        fn(list(X[j]), list(V[j]), list(sol.s[j]), list(sol.s_dot[j]), zero, P) for j in range(n)
    ]


def energy(system: ReferenceSystem, sol: ReferenceSolution) -> np.ndarray:
    """Total mechanical energy ``T_fluid + T_mu + V`` at each sample, shape ``(n,)``.

    ``T_fluid`` is Eq. 3 (line) or Eq. 12 (planar) including the shells and the isolated added
    masses, ``T_mu`` is Eq. 5 / Eq. 15 (generalized) and ``V`` the springs of Eq. 7. It is
    conserved when no commanded mass moves and no damper acts.
    """
    return np.array(_per_sample(system, sol, _compiled(system).energy), dtype=float)


def momentum(system: ReferenceSystem, sol: ReferenceSolution) -> np.ndarray:
    """Total linear momentum ``sum_i dL/dp_i'`` at each sample, shape ``(n, dim)``.

    ``L`` depends on the sphere positions only through their difference and every internal
    mass rides with its sphere, so this is conserved (Noether) for any commanded inputs.
    """
    dim = system.dim
    rows = _per_sample(system, sol, _compiled(system).sphere_momenta)
    arr = np.array(rows, dtype=float).reshape(-1, 2, dim)
    return arr.sum(axis=1)


def sphere_momenta(system: ReferenceSystem, t: float, state: np.ndarray) -> np.ndarray:
    """Each sphere's generalized momentum ``dL/dp_i'`` at one state, shape ``(2, dim)``."""
    model = _Model(system)
    y = np.asarray(state, dtype=float).ravel()
    if y.size != 2 * model.nq:
        raise ValueError(f"state must have {2 * model.nq} entries, got {y.size}")
    X, V, S, SD, SDD = model.split(float(t), y)
    out = model.c.sphere_momenta(X, V, S, SD, SDD, model.P)
    return np.array(out, dtype=float).reshape(2, system.dim)
