"""The averaged model of the sphere near a wall (issue 11, item 3): its slow ODE, from M(h) alone.

The scenario (:mod:`comparisons.scenarios.wall`) sets MuJoCo against this model, which SciPy
integrates from the wall's fluid inertia M(h) alone (no MuJoCo): one sphere (R = 1, rho = 1,
shell mass m = 1) at centre height h0 = 2.5 R above the plane wall y = 0, free on slides along x
(parallel) and y (normal), an internal mass mu = 2 moving along xi(t) = a sin(w t) (a = 0.5 R,
w = 4 pi rad/s) along x (case ``parallel``) or y (case ``normal``).

The averaged model (in the spirit of the paper's Eqs. 4 and 10)
--------------------------------------------------------------
By the wall's symmetry the fluid inertia is diagonal, A = diag(A_par(h), A_perp(h)) (isolated
part included), h the centre height. With M_d(h) = m + mu + A_d(h) the total inertia along the
drive direction d and q(t) = mu xi'(t), the Lagrangian is L = 1/2 (m + A_par) x'^2 + 1/2 (m +
A_perp) h'^2 + 1/2 mu |v + xi' e_d|^2 (v = (x', h')), so

- along the drive the momentum P_d = M_d v_d + q obeys P_d' = dL/dx_d: zero along x (the wall
  is infinite), 1/2 A_perp'(h) h'^2 along h. From P = 0 the fast velocity is v_d = -q / M_d;
- normal to the wall, d/dt (M_perp h' + [d = y] q) = dT/dh at fixed velocities
  = 1/2 A_par'(h) x'^2 + 1/2 A_perp'(h) h'^2.

Write h = H + zeta: H slow, zeta the fast excursion (zero for ``parallel``; for ``normal``
M_perp zeta' = -q, zeta = -mu xi / M_perp(H), amplitude zeta_a = mu a / M_perp = 0.19 R).
Averaging over a period at fixed H (<q> = <q zeta> = 0) gives the slow ODE

    d/dt (M_perp(H) H') = 1/2 A_perp'(H) H'^2 + F(H),
    F(H) = 1/2 A_d'(H) <v_d^2> = 1/2 A_d'(H) mu^2 a^2 w^2 / (2 M_d(H)^2)      (leading order)

from H(0) = h0, H'(0) = 0 (the run starts at zero momentum with xi(0) = 0). Equivalently F =
-d/dH [<q^2> / (2 M_d(H))]: the fast kinetic energy at fixed impulse is a potential that falls
toward the wall. Sign: the image raises the inertia near the wall, Lamb's series M_perp/M0 = 1 +
(3/8)(R/h)^3 + ..., M_par/M0 = 1 + (3/16)(R/h)^3 + ... (M0 = (2/3) pi rho R^3), so A_d' < 0 and
F < 0: attraction, for both drive directions (stronger for the normal drive, 3/8 against 3/16).

Errors of the leading order (the first two for ``normal`` only: ``parallel`` has zeta = 0):

- the force. Its O(zeta/h) term 1/2 A_perp'' <zeta v^2> vanishes (sin cos^2 has zero mean);
  expanding A'/M^2 about H to second order gives F (1 + (g'''/g') zeta_a^2 / 8), g = 1/M_perp,
  g'''/g' = 20/h^2 for the h^-3 law: a relative 2.5 (zeta_a/h)^2, 2.4 % at a mean height 2 R;
- the initial state, O(zeta/h). That O(zeta/h) force oscillates as sin cos^2, whose primitive
  (cos^3) does not vanish at t = 0: the slow momentum starts at A_perp'' zeta_a v_a^2 / (6 w)
  toward the wall, not at 0, a drift error (4/3)(A''/A') zeta_a / (w t) = (16/3) zeta_a /
  (h w t): 2 % after 3 periods, 0.5 % after 12;
- the 2w ripple (both cases). F oscillates as cos 2wt about its mean, a height ripple
  -F cos(2wt) / (4 w^2 M_perp) that starts at its extreme: the mean height starts F / (4 w^2
  M_perp) from h0, 1 / (2 (w t)^2) of the drift F t^2 / (2 M_perp) (t the last period's centre):
  2e-3 after 3 periods.

Together at most 5 % (``normal``) and 5e-3 (``parallel``) for runs of >= 3 periods that stay
above 2 R (:data:`comparisons.scenarios.wall.LEADING_TOLERANCE`). The ``orbit`` model removes
all three. Over the fast orbit h = H + zeta(phi) (quadrature, every order in zeta/h) it averages
the force, F(H) = 1/2 <A_d'(h) q^2 / M_d(h)^2>, and the slow inertia, T_slow = 1/2 <M_perp(h)>
H'^2 (the orbit's spread raises it by 1/2 M_perp'' <zeta^2>); and it starts from the averaged
initial state (:func:`initial_ripple`): momentum -p~(0), height h0 - h~(0) - 1/2 (M'/M)
<zeta^2> (p~, h~ the fast parts that the oscillating force gives momentum and height; the last
term is the orbit's mean above its start, from M_perp zeta' = -q at second order). What it
still neglects carries a further factor A'/M ~ 1e-2 on (zeta_a/h)^2 ~ 6e-3, or (zeta_a/h)^4:
3e-4 allowed (:data:`comparisons.scenarios.wall.ORBIT_TOLERANCE`).

Masses: for ``paper`` the paper's Eqs. 3 and 9 applied to the sphere and its image at d = 2 h,
A_perp = M0 (1 + 3/8 x + 3/64 x^2), A_par = M0 (1 + 3/16 x + 3/64 x^2), x = (R/h)^3 (Lamb's
leading terms plus the paper's d^-6 self term); for ``exact`` the multipole solution
(:func:`hydro_plugin.exact.added_mass`) of the sphere and its image, contracted with the mirror
map and halved, tabulated over h and splined.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from hydro_plugin import exact

R, RHO, SHELL, MU = 1.0, 1.0, 1.0, 2.0
#: Initial centre height above the wall, xi amplitude, drive frequency (rad/s).
H0, AMPLITUDE, DRIVE = 2.5, 0.5, 4.0 * math.pi
#: Height grid of the exact table (R) and quadrature points over the fast phase.
TABLE_H = np.linspace(1.2, 3.0, 37)
PHASES = 64
M0 = 2.0 / 3.0 * math.pi * RHO * R**3


@dataclass(frozen=True)
class WallInertia:
    """Fluid inertia of the sphere near the wall (its isolated part included), elementwise in h:
    ``masses(h)`` -> (A_par, A_perp), ``slopes(h)`` -> their h-derivatives."""

    name: str
    masses: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    slopes: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

    def along(self, case: str, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, A_d') along the drive direction of `case`."""
        k = 0 if case == "parallel" else 1
        return self.masses(h)[k], self.slopes(h)[k]


def paper_inertia() -> WallInertia:
    """The paper's Eqs. 3 and 9 for the sphere and its image (d = 2h): Lamb's leading terms
    3/16 and 3/8 of (R/h)^3 plus the d^-6 self term 3/64 (R/h)^6 (module docstring)."""

    def masses(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (R / h) ** 3
        return M0 * (1 + 3 / 16 * x + 3 / 64 * x * x), M0 * (1 + 3 / 8 * x + 3 / 64 * x * x)

    def slopes(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (R / h) ** 3
        return M0 * (-9 / 16 * x - 18 / 64 * x * x) / h, M0 * (-9 / 8 * x - 18 / 64 * x * x) / h

    return WallInertia("paper", masses, slopes)


def image_masses(h: float) -> tuple[float, float]:
    """(A_par, A_perp) of the exact multipole solution with the image: T = 1/2 of the doubled
    system's energy, the image moving as the mirror of the sphere (V' = diag(1, 1, -1) V)."""
    centres = np.array([[0.0, 0.0, h], [0.0, 0.0, -h]])
    A2 = exact.added_mass(centres, np.array([R, R]), RHO).A
    J = np.vstack([np.eye(3), np.diag([1.0, 1.0, -1.0])])
    A = 0.5 * J.T @ A2 @ J
    return float(A[0, 0]), float(A[2, 2])


def exact_inertia() -> WallInertia:
    """:func:`image_masses` on :data:`TABLE_H`, cubic splines and their derivatives."""
    table = np.array([image_masses(h) for h in TABLE_H])
    splines = [CubicSpline(TABLE_H, table[:, k]) for k in range(2)]

    def inside(h: np.ndarray) -> np.ndarray:
        if not np.all((TABLE_H[0] <= h) & (h <= TABLE_H[-1])):
            lo, hi = float(np.min(h)), float(np.max(h))
            raise ValueError(f"heights {lo:g}..{hi:g} leave the exact table "
                             f"[{TABLE_H[0]:g}, {TABLE_H[-1]:g}] (R)")  # fmt: skip
        return h

    def masses(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return splines[0](inside(h)), splines[1](inside(h))

    def slopes(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return splines[0](inside(h), 1), splines[1](inside(h), 1)

    return WallInertia("exact", masses, slopes)


def fast_orbit(inertia: WallInertia, case: str, H: float, a: float) -> tuple[np.ndarray, ...]:
    """Over the fast phase phi = w t (PHASES points): the height h(phi) = H + zeta(phi) and the
    normal force 1/2 A_d'(h) v_d^2 with v_d = -mu xi' / M_d(h) (zeta = 0 for ``parallel``)."""
    phi = 2.0 * math.pi * np.arange(PHASES) / PHASES
    h = np.full(PHASES, H)
    if case == "normal":
        h = H - MU * a * np.sin(phi) / (SHELL + MU + inertia.masses(H)[1])
    A, dA = inertia.along(case, h)
    return h, 0.5 * dA * (MU * a * DRIVE * np.cos(phi) / (SHELL + MU + A)) ** 2


def mean_force(inertia: WallInertia, case: str, H: float, a: float, orbit: bool) -> float:
    """Period-averaged normal force F(H) on the sphere (module docstring) at mean height H and
    xi amplitude a: leading order, or (`orbit`) averaged over the fast orbit by quadrature."""
    if orbit:
        return float(fast_orbit(inertia, case, H, a)[1].mean())
    A, dA = inertia.along(case, H)
    return float(0.5 * dA * 0.5 * (MU * a * DRIVE) ** 2 / (SHELL + MU + A) ** 2)


def initial_ripple(inertia: WallInertia, case: str, a: float) -> tuple[float, float]:
    """(p~(0), h~(0)): the fast parts of the normal momentum and height at t = 0. p~ is the
    zero-mean primitive in time of the oscillating force along the fast orbit at H0, h~ that of
    p~ / M_perp (Fourier series over w t: harmonic k divided by i k w, then again). The run
    starts at zero momentum, so the slow state starts at (H0 - h~(0), -p~(0))."""
    coef = np.fft.rfft(fast_orbit(inertia, case, H0, a)[1])[1:] / PHASES
    k = np.arange(1, len(coef) + 1) * DRIVE
    M = SHELL + MU + float(inertia.masses(H0)[1])
    return float(2.0 * np.real(np.sum(coef / (1j * k)))), float(
        2.0 * np.real(np.sum(-coef / (k * k))) / M
    )


def averaged_height(
    inertia: WallInertia, case: str, t: np.ndarray, a: float, orbit: bool = False
) -> np.ndarray:
    """H(t) of the slow ODE d/dt (M_perp H') = 1/2 A_perp' H'^2 + F(H) on the times `t`: from
    H = H0 at rest (leading order), or (`orbit`) from the averaged initial state."""

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        H, V = y
        if orbit:  # the slow inertia too is the orbit's mean: T_slow = 1/2 <M_perp(h)> H'^2
            h, force = fast_orbit(inertia, case, H, a)
            A_perp, dA_perp = inertia.masses(h)[1].mean(), inertia.slopes(h)[1].mean()
            force = force.mean()
        else:
            A_perp, dA_perp = inertia.masses(H)[1], inertia.slopes(H)[1]
            force = mean_force(inertia, case, H, a, orbit)
        return [V, (force - 0.5 * dA_perp * V * V) / (SHELL + MU + A_perp)]

    start = [H0, 0.0]
    if orbit:
        M, dM = SHELL + MU + inertia.masses(H0)[1], inertia.slopes(H0)[1]
        p0, h0 = initial_ripple(inertia, case, a)
        start = [H0 - h0, -p0 / M]
        if case == "normal":  # the orbit's mean lies -1/2 (M'/M) <zeta^2> above its start
            start[0] -= 0.5 * dM / M * 0.5 * (MU * a / M) ** 2
    sol = solve_ivp(rhs, (0.0, float(t[-1])), start, t_eval=t, rtol=1e-10, atol=1e-12)
    if not sol.success:
        raise RuntimeError(f"averaged model ({inertia.name}, {case}): {sol.message}")
    return sol.y[0]
