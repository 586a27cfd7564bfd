"""The paper's averaged model: fast kinematic oscillation plus slow, period-averaged drift.

Dear, Kelly and Choset approximate the motion of two coupled spheres by the sum of two responses
(Sec. II.B, Fig. 2): a fast *kinematic* oscillation of each sphere, computed as if the other were
absent (the mechanical connection of Eq. 6) or, for a passive sphere, from the linear response to
its neighbour (Sec. II.C), and a slow *dynamic* drift driven by the period-averaged hydrodynamic
force (Eq. 4 on the line, Eq. 10 across it, Eqs. 13-14 in the plane). This module implements that
model independently of both the MuJoCo plugin and :mod:`comparisons.reference`; it reads only the
parameters of a :class:`mjcf.builder.SystemConfig` and the input objects of
:mod:`comparisons.inputs`.

Units are the caller's consistent set (the paper's are unitless): lengths in model units, time
in seconds, angles in radians, masses in the unit of ``rho R^3``, forces in mass x length / s^2.

Conventions
-----------
Sphere ``i`` has radius ``R_i``, shell mass ``m_i`` and internal mass ``mu_i`` on a slider along
the inertial unit axis ``u_i`` (``"x"`` -> (1, 0), ``"y"`` -> (0, 1)); the fluid has density
``rho``. ``M_i`` is the **isolated** effective mass

    M_i = m_i + (2/3) pi rho R_i^3

(the d -> infinity limit of the ``M_i`` of Eq. 3), ``a_i = mu_i / (mu_i + M_i)`` and
``n0 = pi rho R_1^3 R_2^3``, so that ``N_x = 2 n0 / d^3`` and ``N_y = n0 / d^3`` (Eqs. 3, 9).
``d = |c_2 - c_1|``, ``e = (c_2 - c_1) / d`` points from sphere 1 to sphere 2 and ``n`` is ``e``
turned by +90 degrees. ``[f g]`` is the mean of ``f g`` over an input period.

Fast (kinematic) response
-------------------------
* Commanded mass (Eq. 6): ``x_{i,p}' = -a_i xi_i' u_i``, so sphere ``i`` oscillates as
  ``kin_i(t) = -a_i xi_i(t) u_i`` about its slow position (sphere ``i`` plus its mass keep their
  isolated momentum centre ``p_i + a_i xi_i u_i`` fixed; that centre is the slow variable).
* Compliant mass (Sec. II.C, III.A): the passive sphere's velocity is the steady-state linear
  response ``V_q = H(i w; d) V_c`` to the commanded sphere's Eq. 6 velocity ``V_c`` (complex
  amplitudes at the input frequency ``w``), from the Euler-Lagrange equations of Eq. 7 linearised
  at the current slow separation ``d`` (:func:`_passive_response`). Both spheres' oscillations are
  then zero-mean, ``kin(t) = Re(X e^{i w t}) u``. Only sinusoidal, held or switched-sinusoidal
  commands are supported there; at a switch the steady state of the new piece is used at once
  (transients, including the compliant mass's free oscillation, are not modelled, as in the paper).
  Near the compliant mass's resonance the full system needs a few decay times to build that
  steady state up, so the averaged drift starts early (Fig. 5 parameters at 3.2 rad/s with
  damping 1: the reference's approach lags the near-field model's by about 8 s).

Slow (averaged) response
------------------------
The slow positions ``c_i`` obey ``(M_i + mu_i) c_i'' = F_i``, ``F_i`` the period-averaged
hydrodynamic force on sphere ``i`` evaluated with the fast velocities above. The inertia is the
sphere's **total** isolated inertia ``M_i + mu_i`` because the internal mass rides along with its
sphere on average: averaging ``d/dt (dL/dp_i') = dL/dp_i`` over a period, the sphere momentum
``dL/dp_i' = (M_i + mu_i) p_i' + mu_i xi_i' u_i + (coupling)`` has the slow part
``(M_i + mu_i) c_i'`` (``slow_inertia="sphere"`` uses ``M_i`` alone, for comparison only; it is
far worse, see ``tests/test_averaged.py``). The forces, with ``v_i`` the fast velocities:

* Line of centres (Eq. 4): on sphere 2 along ``e``, ``+6 n0 / d^4 [x1' x2']`` (repulsive when
  positive, i.e. for a phase offset under a quarter period); on sphere 1 the opposite.
* Across the line of centres (Eq. 10): ``-3 n0 / d^4 [y1' y2']`` along ``e`` on sphere 2, the
  opposite sign to Eq. 4: oscillations in phase attract.
* Plane (Eqs. 11, 13, 14), ``transverse="lagrangian"`` (default): the exact period average of
  ``dL/dp_2`` for the coupling term ``v_1^T K(r) v_2`` of Eq. 12, ``K = n0 / d^3 (I - 3 e e^T)``:

      F_2 = n0 / d^4 [(6 S_ee - 3 S_nn) e - 3 (S_en + S_ne) n],    F_1 = -F_2,

  with the body-frame (Eq. 11) means ``S_ee = [xb_1' xb_2']``, ``S_nn = [yb_1' yb_2']``,
  ``S_en = [xb_1' yb_2']``, ``S_ne = [yb_1' xb_2']``. The ``e`` part is Eq. 13 (Eq. 4 plus
  Eq. 10 with Eq. 10's opposite sign). ``transverse="paper"`` replaces the ``n`` part by Eq. 14
  as printed, ``F_{y,1}^b = 3 n0 / d^4 [(xb_2' - xb_1') yb_2']`` and
  ``F_{y,2}^b = 3 n0 / d^4 [(xb_2' - xb_1') yb_1']`` along ``+n``. For the Fig. 10 inputs the two
  are exactly opposite: the printed Eq. 14 turns the line of centres the other way from the full
  Lagrangian (``tests/test_averaged.py`` checks the sense against the reference), and in general
  it is not equal and opposite on the two spheres (it would not conserve momentum).

The paper's model keeps only these ``O(d^-4)`` forces. ``near_field=True`` adds, consistently,
the ``O(d^-7)`` terms it drops (not in the paper; offered to locate the residual error): the
local mechanical connection ``v = -A(c)^{-1} B xi'`` with the full velocity Hessian ``A`` of
Eq. 3/12 + Eq. 5/15 at the slow positions (instead of the diagonal Eq. 6), the ``d^-6`` self
terms of ``M_i(d)`` in the averaged force ``F = 1/2 [v^T dA/dc v]``, and the slow inertia
``A(c)`` (with its velocity terms ``d/dt (A c') - 1/2 c'^T dA/dc c'``) in place of
``M_i + mu_i``. For the compliant cases the fast response then solves the full linearised
three-body system (both spheres and the compliant mass). With a compliant mass the paper's
Eq. 4 term is itself only ``O(d^-7)`` (the passive response ``H`` is ``O(N) = O(d^-3)``), the
order of the terms it drops, so there the paper's model can be off by a factor of two (Fig. 5
parameters at 2 rad/s: it repels 1.9 times as fast as the reference; the near-field model is
within 7 %).

Mean products ``[xi_i' xi_j']`` are analytic for :class:`~comparisons.inputs.Sinusoid` and
:class:`~comparisons.inputs.Hold` (equal frequencies: ``A_i A_j w^2 / 2 cos(phi_i - phi_j)``;
different frequencies: the slow difference-frequency beat is kept and the sum frequency
dropped); :class:`~comparisons.inputs.Switched` inputs are averaged piece by piece (the pieces
active at ``t``); any other input is averaged numerically over the centred window ``window``
(its period, in seconds).

Initial slow positions
----------------------
``initial="centres"`` (default): the oscillation centres implied by the reference's zero-momentum
start (:func:`comparisons.reference.initial_state`): ``c_i(0) = p_i(0) - kin_i(0)`` for commanded
masses, i.e. ``p_i(0) + a_i xi_i(0) u_i`` (for Fig. 2 a slow separation of 7.548; the
reference's first-period mean is 7.56), and ``c_i(0) = p_i(0)`` for a sphere whose compliant
mass starts at rest at ``s = 0``; with a compliant mass the commanded sphere's centre is
``p_c(0) + a_c (xi_c(0) - mean xi_c) u``. Then ``p_hat(0) = p(0)`` for commanded-only systems.
``initial="positions"``: ``c_i(0) = p_i(0)`` (the paper's "8 units apart"). Slow velocities start
at zero. ``tests/test_averaged.py`` measures both against the reference; "centres" is the better.

Contact: the run stops when the approximated positions ``p_hat = c + kin`` touch
(``|p_hat_2 - p_hat_1| = R_1 + R_2``), the reference's criterion.

Measured against the reference (``tests/test_averaged.py``)
----------------------------------------------------------
Fig. 2, "centres": ``|d_hat - d_ref| < 0.05`` until t = 21 (d_ref = 7.06), ``< 0.1`` until
t = 40 (6.72), ``< 0.2`` until t = 53 (5.99), 0.72 just before contact; contact at 76.47 against
78.47 ("positions": 89.25, the paper's "around t = 90", but 0.47 off from the first period).
Repulsion (``xi2 = cos(t - pi/6)``): within 0.01 over 60 s. Fig. 10: positions within 0.017 over
40 s with the line of centres turning clockwise like the reference. ``near_field=True``: Fig. 2
within 0.021 to t = 60, Fig. 10 within 0.002.
"""

from __future__ import annotations

import cmath
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from comparisons.inputs import Hold, Input, Sinusoid, Switched
from mjcf.builder import SystemConfig, mass_joint_name

__all__ = [
    "INITIAL",
    "SLOW_INERTIA",
    "TRANSVERSE",
    "AveragedSolution",
    "averaged",
    "mean_rate_product",
    "slow_forces",
]

INITIAL = ("centres", "positions")
TRANSVERSE = ("lagrangian", "paper")
SLOW_INERTIA = ("total", "sphere")
_AXES = {"x": (1.0, 0.0), "y": (0.0, 1.0)}
_WINDOW_POINTS = 64  # midpoint-rule samples per numerical averaging window
_STEPS_PER_PERIOD = 16  # integrator step limit, so contact of the oscillating p_hat is caught
_ALIGN_TOL = 1e-9
_CENTRE_ITERATIONS = 4  # fixed-point iterations for near-field centres (offset ~ d^-4 small)


@dataclass
class AveragedSolution:
    """Samples of an averaged-model run.

    ``t``: the requested times before contact (s). ``p``: approximated sphere centres
    ``p_hat = slow + kinematic``, shape ``(n, 2, dim)`` (dim 1 on the line, 2 in the plane).
    ``slow``: the slow (averaged) positions, same shape. ``contact_time``: the time ``p_hat``
    touched (``d = R1 + R2``), or ``None``. ``model``: ``"line"``, ``"line_compliant"``,
    ``"perpendicular"`` or ``"planar"``. ``initial``: the slow start used.
    """

    t: np.ndarray
    p: np.ndarray
    slow: np.ndarray
    contact_time: float | None
    model: str
    initial: str

    @property
    def kinematic(self) -> np.ndarray:
        """The fast part ``p - slow``, shape ``(n, 2, dim)``."""
        return self.p - self.slow

    @property
    def separation(self) -> np.ndarray:
        """``|p_hat_2 - p_hat_1|`` at each sample, shape ``(n,)``."""
        return np.linalg.norm(self.p[:, 1, :] - self.p[:, 0, :], axis=-1)

    @property
    def slow_separation(self) -> np.ndarray:
        """``|c_2 - c_1|`` at each sample, shape ``(n,)``."""
        return np.linalg.norm(self.slow[:, 1, :] - self.slow[:, 0, :], axis=-1)


# --------------------------------------------------------------------------------------------
# Inputs: mean products of rates, sinusoidal amplitudes
# --------------------------------------------------------------------------------------------


def _leaf(inp: Input, t: float) -> Input:
    """The non-switched piece of ``inp`` active at ``t``."""
    while isinstance(inp, Switched):
        inp = inp.first if t < inp.t_switch else inp.second
    return inp


def _positive(s: Sinusoid) -> tuple[float, float, float]:
    """``(A, w, phi)`` with ``w >= 0`` such that ``s - offset = A cos(w t + phi)``."""
    if s.omega < 0.0:
        return s.amplitude, -s.omega, -s.phase
    return s.amplitude, s.omega, s.phase


def mean_rate_product(a: Input, b: Input, t: float, window: float | None = None) -> float:
    """The period average ``[a' b']`` of two input rates around ``t`` (length^2 / s^2).

    Sinusoid/Hold pieces: ``A_a A_b w_a w_b / 2 cos((w_a - w_b) t + phi_a - phi_b)`` (the
    sum-frequency part averages out; for equal frequencies this is the constant
    ``A_a A_b w^2 / 2 cos(phi_a - phi_b)``). Switched inputs use the pieces active at ``t``. Any
    other piece is averaged with the midpoint rule over ``[t - window/2, t + window/2]``.
    """
    la, lb = _leaf(a, t), _leaf(b, t)
    if isinstance(la, Hold) or isinstance(lb, Hold):
        return 0.0
    if isinstance(la, Sinusoid) and isinstance(lb, Sinusoid):
        A1, w1, p1 = _positive(la)
        A2, w2, p2 = _positive(lb)
        return 0.5 * A1 * A2 * w1 * w2 * math.cos((w1 - w2) * t + p1 - p2)
    if window is None or not window > 0.0:
        raise ValueError(
            f"cannot average {type(la).__name__} analytically; pass window= (its period, s)"
        )
    h = window / _WINDOW_POINTS
    ts = t - 0.5 * window + h * (np.arange(_WINDOW_POINTS) + 0.5)
    return float(np.mean([la.rate(float(s)) * lb.rate(float(s)) for s in ts]))


def _harmonic(inp: Input, t: float, joint: str) -> tuple[complex, float, float]:
    """``(X, w, mean)`` with ``w >= 0`` and ``xi = mean + Re(X e^{i w t})`` for the active piece."""
    leaf = _leaf(inp, t)
    if isinstance(leaf, Hold):
        return 0j, 0.0, float(leaf.position)
    if isinstance(leaf, Sinusoid):
        A, w, phi = _positive(leaf)
        if w == 0.0:
            return 0j, 0.0, float(leaf.value(t))
        return A * cmath.exp(1j * phi), w, float(leaf.offset)
    raise ValueError(
        f"input '{joint}' drives a compliant neighbour: the averaged model needs Sinusoid, Hold "
        f"or Switched sinusoidal pieces there, got {type(leaf).__name__}"
    )


def _switches(inp: Input) -> list[float]:
    if isinstance(inp, Switched):
        return [float(inp.t_switch), *_switches(inp.first), *_switches(inp.second)]
    return []


def _frequencies(inp: Input) -> list[float]:
    if isinstance(inp, Switched):
        return _frequencies(inp.first) + _frequencies(inp.second)
    if isinstance(inp, Sinusoid):
        return [abs(inp.omega)]
    return []


# --------------------------------------------------------------------------------------------
# System description and coefficients
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Sphere:
    R: float
    M: float  # isolated effective mass m + (2/3) pi rho R^3
    added: float  # isolated added mass (2/3) pi rho R^3
    mu: float
    a: float  # Eq. 6 gain mu / (mu + M)
    u: np.ndarray  # inertial slider axis (dim components)
    input: Input | None
    joint: str
    k: float
    c: float


@dataclass(frozen=True)
class _System:
    rho: float
    variant: str
    dim: int
    spheres: tuple[_Sphere, _Sphere]
    p0: np.ndarray  # (2, dim)

    @property
    def n0(self) -> float:
        return math.pi * self.rho * self.spheres[0].R ** 3 * self.spheres[1].R ** 3

    @property
    def contact(self) -> float:
        return self.spheres[0].R + self.spheres[1].R


def _system(config: SystemConfig, inputs: Mapping[str, Input]) -> _System:
    if len(config.spheres) != 2:
        raise ValueError(f"{config.name}: the averaged model has two spheres")
    dim = 2 if any("y" in s.axes for s in config.spheres) else 1
    spheres = []
    for i, s in enumerate(config.spheres):
        joint = mass_joint_name(config, i)
        commanded = s.mass.commanded
        if commanded and joint not in inputs:
            raise ValueError(f"{config.name}: commanded mass '{joint}' has no input")
        if not commanded and joint in inputs:
            raise ValueError(f"{config.name}: '{joint}' is compliant; it takes no input")
        if dim == 1 and s.mass.axis != "x":
            raise ValueError(f"{config.name}: a line model needs its masses along x")
        added = 2.0 / 3.0 * math.pi * config.rho * s.R**3
        M = s.m + added
        spheres.append(
            _Sphere(
                R=float(s.R),
                M=M,
                added=added,
                mu=float(s.mass.mu),
                a=s.mass.mu / (s.mass.mu + M),
                u=np.array(_AXES[s.mass.axis][:dim]),
                input=inputs[joint] if commanded else None,
                joint=joint,
                k=float(s.mass.k),
                c=float(s.mass.damping),
            )
        )
    unknown = set(inputs) - {mass_joint_name(config, i) for i in range(2)}
    if unknown:
        raise ValueError(f"{config.name}: inputs for unknown joints {sorted(unknown)}")
    if all(s.input is None for s in spheres):
        raise ValueError(f"{config.name}: the averaged model needs a commanded mass")
    p0 = np.array([s.position[:dim] for s in config.spheres], dtype=float)
    return _System(
        rho=float(config.rho), variant=config.variant, dim=dim, spheres=tuple(spheres), p0=p0
    )


def _frame(r: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """``(d, e, n)`` of a separation vector (``n`` is empty on the line)."""
    d = float(np.linalg.norm(r))
    e = r / d
    n = np.array([-e[1], e[0]]) if e.size == 2 else np.zeros(0)
    return d, e, n


@dataclass(frozen=True)
class _Coefficients:
    """Eq. 3 / Eq. 9 coefficients at separation ``d`` and their ``d``-derivatives."""

    Mx: tuple[float, float]  # M_i(d) along the line of centres (Eq. 3)
    My: tuple[float, float]  # M_i'(d) across it (Eq. 9; "lamb" variant: self term 3/4)
    Nx: float
    Ny: float
    dMx: tuple[float, float]
    dMy: tuple[float, float]
    dNx: float
    dNy: float


def _coefficients(system: _System, d: float) -> _Coefficients:
    r6 = system.spheres[0].R ** 3 * system.spheres[1].R ** 3
    cy = 0.75 if system.variant == "lamb" else 3.0
    ex = [s.added * 3.0 * r6 / d**6 for s in system.spheres]
    ey = [s.added * cy * r6 / d**6 for s in system.spheres]
    Nx = 2.0 * system.n0 / d**3
    return _Coefficients(
        Mx=(system.spheres[0].M + ex[0], system.spheres[1].M + ex[1]),
        My=(system.spheres[0].M + ey[0], system.spheres[1].M + ey[1]),
        Nx=Nx,
        Ny=Nx / 2.0,
        dMx=(-6.0 * ex[0] / d, -6.0 * ex[1] / d),
        dMy=(-6.0 * ey[0] / d, -6.0 * ey[1] / d),
        dNx=-3.0 * Nx / d,
        dNy=-1.5 * Nx / d,
    )


def _hessian(system: _System, r: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Velocity Hessian ``A`` of Eq. 3/12 + Eq. 5/15 (masses riding along) and ``dA/dr_c``.

    ``A`` is ``(2 dim, 2 dim)`` for the sphere velocities ``(v_1, v_2)``:
    ``A_ii = M_i^x E + M_i^y (I - E) + mu_i I`` and ``A_12 = -N_x E + N_y (I - E)`` with
    ``E = e e^T``. It depends on ``r = c_2 - c_1`` only (``dA/dc_1 = -dA/dr``).
    """
    dim = system.dim
    d, e, _ = _frame(r)
    co = _coefficients(system, d)
    eye = np.eye(dim)
    E = np.outer(e, e)
    P = eye - E

    def assemble(mx, my, mus, nx, ny, Eb, Pb):
        A = np.zeros((2 * dim, 2 * dim))
        for i in range(2):
            A[i * dim : (i + 1) * dim, i * dim : (i + 1) * dim] = mx[i] * Eb + my[i] * Pb + mus[i]
        off = -nx * Eb + ny * Pb
        A[:dim, dim:] = off
        A[dim:, :dim] = off.T
        return A

    mus = [s.mu * eye for s in system.spheres]
    A = assemble(co.Mx, co.My, mus, co.Nx, co.Ny, E, P)
    zero = [np.zeros((dim, dim))] * 2
    dA = []
    for c in range(dim):
        uc = eye[c]
        dE = (np.outer(uc, e) + np.outer(e, uc) - 2.0 * e[c] * E) / d
        part_d = assemble(co.dMx, co.dMy, zero, co.dNx, co.dNy, E, P) * e[c]
        part_e = assemble(co.Mx, co.My, zero, co.Nx, co.Ny, dE, -dE)
        dA.append(part_d + part_e)
    return A, dA


def _mass_coupling(system: _System) -> np.ndarray:
    """``B`` with ``dT/dv = A v + B xi'``: column ``j`` is ``mu_j u_j`` in sphere ``j``'s block."""
    dim = system.dim
    B = np.zeros((2 * dim, 2))
    for j, s in enumerate(system.spheres):
        B[j * dim : (j + 1) * dim, j] = s.mu * s.u
    return B


# --------------------------------------------------------------------------------------------
# The four model variants: fast response, averaged force, slow inertia
# --------------------------------------------------------------------------------------------


class _Model:
    """One averaged model: ``kinematic``, slow ``accel`` and the ``centres`` offset."""

    name = ""

    def __init__(self, system: _System, window: float | None) -> None:
        self.system = system
        self.window = window
        self.dim = system.dim

    def kinematic(self, t: float, slow: np.ndarray) -> np.ndarray:  # (2, dim)
        raise NotImplementedError

    def accel(self, t: float, slow: np.ndarray, vel: np.ndarray) -> np.ndarray:  # (2, dim)
        raise NotImplementedError

    def forces(self, t: float, slow: np.ndarray) -> np.ndarray:  # (2, dim)
        raise NotImplementedError

    def centre_offset(self, t: float, slow: np.ndarray) -> np.ndarray:
        """``c - p`` implied by a zero-momentum start at ``t``."""
        return -self.kinematic(t, slow)

    def rate_products(self, t: float) -> np.ndarray:
        """``G[i, j] = [xi_i' xi_j']`` of the two commanded masses."""
        G = np.zeros((2, 2))
        inp = [s.input for s in self.system.spheres]
        for i in range(2):
            for j in range(i, 2):
                G[i, j] = G[j, i] = mean_rate_product(inp[i], inp[j], t, self.window)
        return G


class _PaperCommanded(_Model):
    """Both masses commanded: Eq. 6 fast response, Eqs. 4/10/13/14 forces, ``M_i + mu_i``."""

    def __init__(self, system, window, transverse: str, slow_inertia: str) -> None:
        super().__init__(system, window)
        self.name = "line" if system.dim == 1 else "planar"
        self.transverse = transverse
        self.inertia = np.array(
            [s.M + s.mu if slow_inertia == "total" else s.M for s in system.spheres]
        )

    def kinematic(self, t, slow):
        return np.array([-s.a * s.input.value(t) * s.u for s in self.system.spheres])

    def forces(self, t, slow):
        system = self.system
        s1, s2 = system.spheres
        G = self.rate_products(t)
        d, e, n = _frame(slow[1] - slow[0])
        # Body components (Eq. 11) of the Eq. 6 velocities per unit -xi_i'.
        xb = [s.a * float(s.u @ e) for s in (s1, s2)]
        yb = [s.a * float(s.u @ n) for s in (s1, s2)] if system.dim == 2 else [0.0, 0.0]

        def mean(b1, b2, i, j):  # [b1_i' b2_j'] of body components of the fast velocities
            return b1[i] * b2[j] * G[i, j]

        scale = system.n0 / d**4
        along = scale * (6.0 * mean(xb, xb, 0, 1) - 3.0 * mean(yb, yb, 0, 1))  # Eqs. 4, 10, 13
        F = np.zeros((2, system.dim))
        F[1] += along * e
        F[0] -= along * e
        if system.dim == 2:
            if self.transverse == "lagrangian":
                across = -3.0 * scale * (mean(xb, yb, 0, 1) + mean(yb, xb, 0, 1))
                F[1] += across * n
                F[0] -= across * n
            else:  # Eq. 14 as printed
                F[0] += 3.0 * scale * (mean(xb, yb, 1, 1) - mean(xb, yb, 0, 1)) * n
                F[1] += 3.0 * scale * (mean(xb, yb, 1, 0) - mean(xb, yb, 0, 0)) * n
        return F

    def accel(self, t, slow, vel):
        return self.forces(t, slow) / self.inertia[:, None]


class _NearCommanded(_Model):
    """Both masses commanded, with the ``O(d^-7)`` terms (``near_field=True``)."""

    def __init__(self, system, window) -> None:
        super().__init__(system, window)
        self.name = "line" if system.dim == 1 else "planar"
        self.B = _mass_coupling(system)

    def connection(self, slow):
        A, dA = _hessian(self.system, slow[1] - slow[0])
        return -np.linalg.solve(A, self.B), A, dA  # v = C xi'

    def kinematic(self, t, slow):
        C, _, _ = self.connection(slow)
        xi = np.array([s.input.value(t) for s in self.system.spheres])
        return (C @ xi).reshape(2, self.dim)

    def _force(self, t, slow, C, dA):
        S = C @ self.rate_products(t) @ C.T  # [v v^T]
        F2 = np.array([0.5 * float(np.sum(S * dAc)) for dAc in dA])
        return np.array([-F2, F2])

    def forces(self, t, slow):
        C, _, dA = self.connection(slow)
        return self._force(t, slow, C, dA)

    def accel(self, t, slow, vel):
        C, A, dA = self.connection(slow)
        F = self._force(t, slow, C, dA).ravel()
        q = vel.ravel()
        rdot = vel[1] - vel[0]
        # d/dt (A c') - 1/2 c'^T dA/dc c' = F; dA/dc_2 = dA/dr = -dA/dc_1.
        quad = np.array([0.5 * q @ dAc @ q for dAc in dA])
        F = F + np.concatenate([-quad, quad])
        Adot = sum(dAc * rdot[c] for c, dAc in enumerate(dA))
        return np.linalg.solve(A, F - Adot @ q).reshape(2, self.dim)


class _Compliant(_Model):
    """One commanded, one compliant mass moving along or across the fixed line of centres."""

    def __init__(self, system, window, slow0: np.ndarray, near_field: bool, slow_inertia: str):
        super().__init__(system, window)
        c = 0 if system.spheres[0].input is not None else 1
        self.cmd, self.q = c, 1 - c
        u_c, u_q = system.spheres[c].u, system.spheres[1 - c].u
        if not np.allclose(u_c, u_q):
            raise ValueError("with a compliant mass both masses must move along the same axis")
        self.u = u_c
        _, self.e, _ = _frame(slow0[1] - slow0[0])
        cos = abs(float(u_c @ self.e))
        if abs(cos - 1.0) < _ALIGN_TOL:
            self.transverse = False
        elif cos < _ALIGN_TOL:
            self.transverse = True
        else:
            raise ValueError(
                "with a compliant mass the masses must move along (Sec. II.C) or across "
                "(Sec. III.A) the line of centres"
            )
        self.name = "perpendicular" if self.transverse else "line_compliant"
        self.near_field = near_field
        sph = system.spheres
        self.inertia = np.array([s.M + s.mu if slow_inertia == "total" else s.M for s in sph])

    def separation(self, slow) -> float:
        return float((slow[1] - slow[0]) @ self.e)

    def _direction_matrices(self, d: float):
        """2x2 ``A`` and ``dA/dd`` of the sphere velocities along the mass axis (Eq. 3 or 9)."""
        co = _coefficients(self.system, d)
        mu = [s.mu for s in self.system.spheres]
        if self.transverse:
            m, dm, kap, dkap = co.My, co.dMy, co.Ny, co.dNy
        else:
            m, dm, kap, dkap = co.Mx, co.dMx, -co.Nx, -co.dNx
        A = np.array([[m[0] + mu[0], kap], [kap, m[1] + mu[1]]])
        dA = np.array([[dm[0], dkap], [dkap, dm[1]]])
        return A, dA

    def fast(self, t: float, d: float) -> tuple[np.ndarray, float, float]:
        """Complex position amplitudes ``X`` (by sphere) along ``u``, ``w`` and the mean command."""
        sc = self.system.spheres[self.cmd]
        Xi, w, mean = _harmonic(sc.input, t, sc.joint)
        X = np.zeros(2, complex)
        if w == 0.0:
            return X, 0.0, mean
        if not self.near_field:
            X[self.cmd] = -sc.a * Xi  # Eq. 6
            X[self.q] = _passive_response(self.system, self.q, d, w, self.transverse) * X[self.cmd]
            return X, w, mean
        # Full linearised system (spheres along u and the compliant mass), s = i w:
        # s^2 (A X + mu_q S e_q + mu_c Xi e_c) = 0,  mu_q s^2 (X_q + S) + (c s + k) S = 0.
        A, _ = self._direction_matrices(d)
        sq = self.system.spheres[self.q]
        lam = 1j * w
        K = np.zeros((3, 3), complex)
        rhs = np.zeros(3, complex)
        K[:2, :2] = A
        K[self.q, 2] = sq.mu
        rhs[self.cmd] = -sc.mu * Xi
        K[2, self.q] = sq.mu * lam**2
        K[2, 2] = sq.mu * lam**2 + sq.c * lam + sq.k
        sol = np.linalg.solve(K, rhs)
        return sol[:2], w, mean

    def kinematic(self, t, slow):
        X, w, _ = self.fast(t, self.separation(slow))
        return np.outer((X * cmath.exp(1j * w * t)).real, self.u)

    def centre_offset(self, t, slow):
        # Linear momentum A q' + B s' is conserved from the zero-momentum start, so the centres
        # are p(0) + A^{-1} B (s(0) - mean s); the compliant mass starts at rest at s = 0.
        sc = self.system.spheres[self.cmd]
        _, _, mean = self.fast(t, self.separation(slow))
        ds = sc.input.value(t) - mean
        shift = np.zeros(2)
        if self.near_field:
            A, _ = self._direction_matrices(self.separation(slow))
            shift = np.linalg.solve(A, np.eye(2)[self.cmd] * sc.mu * ds)
        else:
            shift[self.cmd] = sc.a * ds
        return np.outer(shift, self.u)

    def forces(self, t, slow):
        d = self.separation(slow)
        X, w, _ = self.fast(t, d)
        S = 0.5 * w * w * np.real(np.outer(X, X.conj()))  # [v_i v_j]
        if self.near_field:
            _, dA = self._direction_matrices(d)
            along = 0.5 * float(np.sum(S * dA))
        else:
            coeff = -3.0 if self.transverse else 6.0  # Eq. 10 / Eq. 4
            along = coeff * self.system.n0 / d**4 * S[0, 1]
        return np.array([-along * self.e, along * self.e])

    def accel(self, t, slow, vel):
        F = self.forces(t, slow)
        if not self.near_field:
            return F / self.inertia[:, None]
        # Slow motion along e with the Eq. 3 inertia of the spheres (masses riding along).
        d = self.separation(slow)
        co = _coefficients(self.system, d)
        mu = [s.mu for s in self.system.spheres]
        A = np.array([[co.Mx[0] + mu[0], -co.Nx], [-co.Nx, co.Mx[1] + mu[1]]])
        dA = np.array([[co.dMx[0], -co.dNx], [-co.dNx, co.dMx[1]]])
        z = vel @ self.e
        ddot = z[1] - z[0]
        quad = 0.5 * z @ dA @ z
        f = np.array([-quad, quad]) + F @ self.e - ddot * dA @ z
        return np.outer(np.linalg.solve(A, f), self.e)


def _passive_response(system: _System, passive: int, d: float, w: float, transverse: bool):
    """Steady-state ratio ``H = V_q / V_c`` of passive to commanded sphere velocity (Sec. II.C).

    Linearising Eq. 7 (or its Eq. 9 analogue across the line) at rest at separation ``d``, with
    ``kappa = -N_x`` along the line (Eq. 3) or ``+N_y`` across it (Eq. 9), ``D = mu s^2 + c s + k``
    and the passive sphere's ``M_q(d)`` of Eq. 3 (Eq. 9 across)::

        (M_q + mu) s^2 X_q + kappa s^2 X_c + mu s^2 S = 0,   D S + mu s^2 X_q = 0
        =>  H(s) = X_q / X_c = -kappa D / (M_q mu s^2 + (M_q + mu)(c s + k)),

    the biquadratic of Sec. II.C, at ``s = i w`` (dimensionless; ``w`` in rad/s). The commanded
    sphere's motion ``X_c`` is taken as given (Eq. 6), its back-reaction neglected.
    """
    s = system.spheres[passive]
    co = _coefficients(system, d)
    kappa = co.Ny if transverse else -co.Nx
    Mq = co.My[passive] if transverse else co.Mx[passive]
    lam = 1j * w
    D = s.mu * lam**2 + s.c * lam + s.k
    den = Mq * s.mu * lam**2 + (Mq + s.mu) * (s.c * lam + s.k)
    if den == 0:
        raise ValueError(f"input frequency {w!r} rad/s is at the undamped resonance of {s.joint}")
    return -kappa * D / den


def _model(
    system: _System,
    slow0: np.ndarray,
    window: float | None,
    transverse: str,
    slow_inertia: str,
    near_field: bool,
) -> _Model:
    if all(s.input is not None for s in system.spheres):
        if near_field:
            return _NearCommanded(system, window)
        return _PaperCommanded(system, window, transverse, slow_inertia)
    return _Compliant(system, window, slow0, near_field, slow_inertia)


def _check_options(initial: str, transverse: str, slow_inertia: str, near_field: bool) -> None:
    if initial not in INITIAL:
        raise ValueError(f"initial must be one of {INITIAL}, got {initial!r}")
    if transverse not in TRANSVERSE:
        raise ValueError(f"transverse must be one of {TRANSVERSE}, got {transverse!r}")
    if slow_inertia not in SLOW_INERTIA:
        raise ValueError(f"slow_inertia must be one of {SLOW_INERTIA}, got {slow_inertia!r}")
    if near_field and (transverse != "lagrangian" or slow_inertia != "total"):
        raise ValueError(
            "near_field=True derives the transverse force and the slow inertia from the "
            "Lagrangian; leave transverse='lagrangian' and slow_inertia='total'"
        )


def slow_forces(
    config: SystemConfig,
    inputs: Mapping[str, Input],
    slow_positions,
    t: float = 0.0,
    *,
    window: float | None = None,
    transverse: str = "lagrangian",
    near_field: bool = False,
) -> np.ndarray:
    """The averaged hydrodynamic forces on both spheres at slow positions ``c``, shape (2, dim).

    ``slow_positions``: shape ``(2, dim)`` (dim 1 for line configs); ``t`` selects the active
    input pieces (s). Units: mass x length / s^2. With a compliant mass the line of centres is
    that of ``slow_positions``.
    """
    _check_options("centres", transverse, "total", near_field)
    system = _system(config, inputs)
    slow = np.asarray(slow_positions, dtype=float).reshape(2, system.dim)
    return _model(system, slow, window, transverse, "total", near_field).forces(float(t), slow)


# --------------------------------------------------------------------------------------------
# Integration
# --------------------------------------------------------------------------------------------


def averaged(
    config: SystemConfig,
    inputs: Mapping[str, Input],
    t_eval,
    initial: str = "centres",
    *,
    p0=None,
    window: float | None = None,
    transverse: str = "lagrangian",
    slow_inertia: str = "total",
    near_field: bool = False,
    rtol: float = 1e-9,
    atol: float = 1e-11,
) -> AveragedSolution:
    """Integrate the averaged model of ``config`` driven by ``inputs`` (module docstring).

    ``inputs`` maps the commanded joints ('xi1', 'eta1', ...) to inputs, as for
    :func:`comparisons.systems.reference_system`. The model is chosen from ``config``: both
    masses commanded on a line -> ``"line"`` (Eqs. 4, 6); one compliant mass moving along the
    line of centres -> ``"line_compliant"`` (Sec. II.C + Eq. 4); one compliant mass moving
    across it -> ``"perpendicular"`` (Sec. III.A, Eq. 10; slow motion along the fixed line of
    centres); both commanded in the plane -> ``"planar"`` (Eqs. 11, 13, 14; Sec. III.A with both
    masses commanded is its special case ``u_i`` perpendicular to ``e``).

    ``t_eval``: strictly increasing sample times (s); the run starts at ``t_eval[0]``.
    ``initial``: ``"centres"`` (default) or ``"positions"`` (module docstring). ``p0``: initial
    sphere centres ``(2, dim)``, default the config's. ``window``: averaging window (s) for
    commands that are not sinusoids. ``transverse``: ``"lagrangian"`` or ``"paper"`` (Eq. 14 as
    printed). ``slow_inertia``: ``"total"`` (``M_i + mu_i``) or ``"sphere"`` (``M_i``).
    ``near_field``: add the ``O(d^-7)`` terms the paper drops. Stops at contact of ``p_hat``.
    """
    _check_options(initial, transverse, slow_inertia, near_field)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2 or not np.all(np.diff(t_eval) > 0.0):
        raise ValueError("t_eval must be a strictly increasing 1-D array of at least 2 times")
    if not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval must be finite")
    system = _system(config, inputs)
    dim = system.dim
    pos = system.p0 if p0 is None else np.asarray(p0, dtype=float).reshape(2, dim)
    if not np.linalg.norm(pos[1] - pos[0]) > system.contact:
        raise ValueError("spheres overlap or touch at the start")
    t0 = float(t_eval[0])
    model = _model(system, pos, window, transverse, slow_inertia, near_field)
    slow0 = pos.copy()
    if initial == "centres":
        for _ in range(_CENTRE_ITERATIONS):  # exact after one pass unless near_field
            slow0 = pos + model.centre_offset(t0, slow0)
    if not np.linalg.norm(slow0[1] - slow0[0]) > system.contact:
        raise ValueError("the slow start overlaps or touches")

    def rhs(t, y):
        slow = y[: 2 * dim].reshape(2, dim)
        vel = y[2 * dim :].reshape(2, dim)
        return np.concatenate([y[2 * dim :], model.accel(t, slow, vel).ravel()])

    def contact(t, y):
        slow = y[: 2 * dim].reshape(2, dim)
        p = slow + model.kinematic(t, slow)
        return float(np.linalg.norm(p[1] - p[0])) - system.contact

    contact.terminal = True
    contact.direction = -1

    sph = system.spheres
    freqs = [w for s in sph if s.input is not None for w in _frequencies(s.input) if w > 0]
    periods = [2.0 * math.pi / w for w in freqs] + ([window] if window else [])
    max_step = min(periods) / _STEPS_PER_PERIOD if periods else np.inf
    y = np.concatenate([slow0.ravel(), np.zeros(2 * dim)])
    if contact(t0, y) <= 0.0:
        raise ValueError("the approximated positions overlap or touch at the start")
    # Integrate piecewise between input switches (the averaged force jumps there).
    t_end = float(t_eval[-1])
    breaks = sorted({b for s in sph if s.input is not None for b in _switches(s.input)})
    bounds = [t0, *[b for b in breaks if t0 < b < t_end], t_end]
    times, states = [], []
    contact_time = None
    for a, b in itertools.pairwise(bounds):
        last = b == t_end
        seg_t = t_eval[(t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))]
        res = solve_ivp(
            rhs,
            (a, b),
            y,
            method="DOP853",
            t_eval=seg_t,
            events=contact,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            dense_output=not last,
        )
        if res.status == -1:
            raise RuntimeError(f"averaged model integration failed on [{a}, {b}]: {res.message}")
        times.append(res.t)
        states.append(res.y.T)
        if res.status == 1:
            contact_time = float(res.t_events[0][0])
            break
        if not last:
            y = res.sol(b)
    t_out = np.concatenate(times)
    y_out = np.concatenate(states, axis=0)
    if contact_time is not None:
        keep = t_out < contact_time
        t_out, y_out = t_out[keep], y_out[keep]
    slow = y_out[:, : 2 * dim].reshape(-1, 2, dim)
    kin = [model.kinematic(float(tt), sl) for tt, sl in zip(t_out, slow, strict=True)]
    p = slow + (np.array(kin) if kin else np.empty((0, 2, dim)))
    return AveragedSolution(
        t=t_out, p=p, slow=slow, contact_time=contact_time, model=model.name, initial=initial
    )
