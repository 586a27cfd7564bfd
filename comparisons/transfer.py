"""Transfer function from the driven sphere's velocity to the passive one's (Sec. II.C, III.A).

One internal mass is commanded (``xi1`` or ``eta1``), the other sits on a spring (Eq. 7). The
paper linearises the Euler-Lagrange equations of ``L = T_x + T_xi - V_xi`` (Eqs. 3, 5, 7; Eq. 9
for motion across the line of centres) about the initial configuration -- spheres at rest at their
positions, both masses at 0 -- into ``X' = A X + B xi1`` with ``X = (x1, x2, xi2, x1', x2',
xi2')`` and reads off the transfer function ``H(s) = X2'(s) / X1'(s)`` of Figs. 3, 4 and 7,
biquadratic with positive coefficients (Sec. II.C).

Closed form
-----------
At the rest configuration the inertia is constant and every velocity-dependent force is
quadratic, so only the spring and the inertia survive linearisation. With the passive sphere's
effective mass ``M2`` (Eq. 3; for transverse motion the ``M2`` of Eq. 9, which differs only in
the ``"lamb"`` variant), its internal mass ``mu2``, stiffness ``k``, damping ``c`` and the coupling
``n`` of the Lagrangian's cross term ``-n v1 v2`` (``n = N_x`` along the line of centres, Eq. 3;
``n = -N_y = -N_x / 2`` across it, Eq. 9), the passive sphere's two equations give ::

    H(s) = n (mu2 s^2 + c s + k) / (M2 mu2 s^2 + (M2 + mu2) (c s + k)).

It is independent of the driven sphere (``mu1``, ``M1``): whatever moves sphere 1, sphere 2 answers
through the fluid coupling. Undamped, ``H`` is real on the imaginary axis with

    zero  omega_z = sqrt(k / mu2)                   (the compliant mass's own resonance),
    pole  omega_p = sqrt(k (M2 + mu2) / (M2 mu2))  = omega_z sqrt(1 + mu2 / M2) > omega_z,

and its phase is exactly 0 or pi: pi (x2' against x1') between them, 0 outside (line case).

Sign conventions and units
--------------------------
Frequencies in rad/s, phases in rad. ``phase = arg H`` is the phase *lead* of x2' over x1':
``x1' = a cos(w t)`` gives ``x2' = |H| a cos(w t + phase)``, and the mean product is
``[x1' x2'] = a^2 |H| cos(phase) / 2``.

* Along the line of centres (``line_compliant``), Eq. 4: the mean force is *repulsive* for
  ``[x1' x2'] > 0`` and attractive otherwise, i.e. attraction where ``|phase| > pi / 2`` (the
  velocities more than a quarter period apart).
* Across it (``perpendicular``), Eq. 10 acts opposite to Eq. 4 ("the spheres experience attraction
  when y1' and y2' are in phase by at least a quarter cycle", i.e. within a quarter period of each
  other): attraction where ``|phase| < pi / 2``. There ``n < 0``, so ``H`` is negative (phase pi,
  out of phase, repulsion) at low and high frequency, as Fig. 7 says.

In both cases the attraction band is ``{w : g(w^2) < 0}`` with
``g(u) = (k - mu2 u)(B k - M2 mu2 u) + B c^2 u`` and ``B = M2 + mu2``: undamped it is exactly
``(omega_z, omega_p)``; damping narrows it and removes it once ``c`` is large enough.

This is the paper's criterion: the sign of the cross-term forces of Eqs. 4 and 10 alone. The
d-dependence of the effective masses (the ``3 R1^3 R2^3 / d^6`` of Eq. 3, Eq. 9) adds a mean force
that always attracts, ``2 kappa pi rho R_i^3 R1^3 R2^3 / d^7 [v_i^2]`` per sphere (``kappa = 3``;
``3/4`` across the line in the ``"lamb"`` variant). Relative to the cross term it weighs
``(R^3 / d^3)(1 + |H|^2) / |H|`` along the line and ``2 kappa / 3`` times that across it, which is
*not* small because ``|H|`` is only a few percent: for ``line_compliant`` (k = 45) the full
dynamics also attract just below ``omega_z`` (MuJoCo rollouts, 30 s: inward drift at 2.85 and
2.95 rad/s, outward at 2.6 rad/s, against the band (3, 3.418)); for ``perpendicular`` in the
``"paper"`` variant the self term outweighs the out-of-phase repulsion, so the spheres attract
(slowly) at 0.8 and 3 rad/s too, while the ``"lamb"`` variant repels at 3 rad/s as Fig. 7 says.
:func:`mean_radial_force` gives the leading-order mean force with both terms.

Three derivations, cross-checked by ``tests/test_transfer.py``
------------------------------------------------------------
* :func:`closed_form_transfer` -- the formula above, from Eqs. 3, 5, 7, 9.
* :func:`analytic_transfer` -- central differences of the independent reference's equations of
  motion (:mod:`comparisons.reference`, sympy-derived from the same Lagrangian) at the rest state.
* :func:`mujoco_transfer` -- ``mujoco.mjd_transitionFD`` of the compiled MJCF model with the
  fluid plugin installed.

All three reduce the linear dynamics ``q'' = K q + C q' + g u`` to ``H`` the same way
(:func:`_eliminate`): the driven sphere's row gives ``u`` in terms of ``x1''``; substituting it in
the passive sphere's and the compliant mass's rows leaves a two-degree-of-freedom system driven
by ``x1''`` whose response is ``X2 / X1 = X2' / X1'``. This is exactly the ratio
``G_{x2' <- u} / G_{x1' <- u}`` for any input ``u`` that acts on the driven sphere's side only
(``xi1`` itself, or the servo control, whose dynamics cancel), computed without polynomial
pole-zero cancellation. Entries that must vanish by structure (the passive rows' dependence on the
sphere positions, velocities, on ``xi1`` and, in the plane, on the other axis) are checked.

Continuous time from MuJoCo's discrete linearisation
----------------------------------------------------
MuJoCo's Euler is semi-implicit: ``v+ = v + h a(q, v, u)``, then ``q+ = q + h v+``. The velocity
rows of its one-step Jacobian are therefore exactly ``[h da/dq, I + h da/dv, h da/du]`` (the
model is linearised with implicit joint damping switched off, ``mjDSBL_EULERDAMP``, which would
otherwise replace ``M`` by ``M + h D``; the plugin follows that flag). This gives the continuous
Jacobians MuJoCo evaluates, to finite-difference accuracy, and is what :func:`mujoco_transfer`
uses. ``logm(A_d) / h`` instead returns the generator whose exact flow *is* Euler's map: it differs
from the physics by O(h w), negligible for the 1-10 rad/s dynamics but not for the commanded-mass
servo (``w_servo h = 0.25`` by construction): the position/velocity mixing it introduces in the
servo modes leaks into the velocity states and leaves 5 % (line_compliant) to 20 %
(perpendicular) error in ``|H|`` over 0.1-10 rad/s. :func:`mujoco_frequency_response` offers it
for comparison, with the discrete response at ``z = exp(j w h)`` (within 1e-5 undamped, O(h)).
``mjd_transitionFD`` does not support RK4; an RK4 configuration is linearised with Euler, which
yields the same continuous Jacobians.

``mjd_transitionFD`` perturbs the controls with the position and velocity stages skipped, and
passive forces -- where the fluid plugin lives -- are computed in the velocity stage; the plugin's
force depends on the controls (it solves the coupled acceleration), so ``mjd_transitionFD``'s ``B``
misses the fluid coupling entirely (its passive-sphere entries are zero). ``B`` is therefore taken
from full ``mj_step`` central differences; ``A`` (state perturbations re-run the passive stage) is
``mjd_transitionFD``'s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
import scipy.linalg
from scipy import optimize, signal

import hydro_plugin
from comparisons import reference
from comparisons.systems import reference_positions, reference_system
from mjcf import builder
from mjcf.builder import SystemConfig, mass_joint_name

__all__ = [
    "BodeCurve",
    "ClosedForm",
    "MujocoLinearisation",
    "Roles",
    "analytic_transfer",
    "attraction",
    "attraction_band",
    "bode",
    "closed_form_coefficients",
    "closed_form_transfer",
    "mujoco_frequency_response",
    "mujoco_linearisation",
    "mujoco_transfer",
    "mean_radial_force",
    "paper_curves",
    "phase_of",
    "plot_bode",
    "quarter_period_crossings",
    "roles",
    "zero_pole",
]

#: Structural entries of the reduced passive rows must be below this, relative to the kept ones.
_STRUCTURE_RTOL = 1e-6
_UNIT_AXES = {"x": np.array([1.0, 0.0]), "y": np.array([0.0, 1.0])}


# --------------------------------------------------------------------------- configuration roles


@dataclass(frozen=True)
class Roles:
    """Which sphere is driven, which is passive, and how the masses move.

    ``driven``/``passive``: 0-based sphere indices (commanded and compliant mass). ``axis``: the
    common internal-mass axis ("x" or "y"), the velocity component in ``H``. ``along_line``: True
    when that axis is the line of centres (Sec. II, Eq. 4), False when it is perpendicular to it
    (Sec. III.A, Eq. 10).
    """

    driven: int
    passive: int
    axis: str
    along_line: bool


def roles(config: SystemConfig) -> Roles:
    """The :class:`Roles` of a two-sphere configuration with one commanded, one compliant mass."""
    if len(config.spheres) != 2:
        raise ValueError(f"{config.name}: transfer functions need two spheres")
    commanded = [i for i, s in enumerate(config.spheres) if s.mass.commanded]
    if len(commanded) != 1:
        raise ValueError(
            f"{config.name}: need exactly one commanded and one compliant internal mass "
            f"(e.g. builder.line_compliant or builder.perpendicular), got {len(commanded)} "
            "commanded"
        )
    a = commanded[0]
    b = 1 - a
    axis = config.spheres[a].mass.axis
    if config.spheres[b].mass.axis != axis:
        raise ValueError(f"{config.name}: both internal masses must move along the same axis")
    for i in (a, b):
        if axis not in config.spheres[i].axes:
            raise ValueError(f"{config.name}: sphere{i + 1} cannot translate along {axis}")
    pa, pb = (np.asarray(config.spheres[i].position, float) for i in (a, b))
    e = (pb - pa) / np.linalg.norm(pb - pa)
    cos = abs(float(e @ _UNIT_AXES[axis]))
    if abs(cos - 1.0) < 1e-12:
        along = True
    elif cos < 1e-12:
        along = False
    else:
        raise ValueError(
            f"{config.name}: the internal-mass axis must be along or across the line of centres"
        )
    return Roles(driven=a, passive=b, axis=axis, along_line=along)


def _with_damping(config: SystemConfig, damping: float | None) -> SystemConfig:
    if damping is None:
        return config
    if not (math.isfinite(damping) and damping >= 0):
        raise ValueError(f"damping must be finite and >= 0, got {damping!r}")
    return config.with_sphere(roles(config).passive, mass_damping=float(damping))


# --------------------------------------------------------------------------- closed form


@dataclass(frozen=True)
class ClosedForm:
    """Parameters of the closed-form ``H`` (module docstring): the passive sphere's effective
    mass ``M2`` (Eq. 3 or 9), its internal mass ``mu2``, spring ``k`` and damping ``c`` (Eq. 7),
    and the signed coupling ``n`` of the Lagrangian's cross term ``-n v1 v2`` (Eqs. 3, 9)."""

    n: float
    M2: float
    mu2: float
    k: float
    c: float

    @property
    def num(self) -> list[float]:
        return [self.n * self.mu2, self.n * self.c, self.n * self.k]

    @property
    def den(self) -> list[float]:
        B = self.M2 + self.mu2
        return [self.M2 * self.mu2, B * self.c, B * self.k]


def closed_form_coefficients(config: SystemConfig, damping: float | None = None) -> ClosedForm:
    """``n, M2, mu2, k, c`` of the closed-form ``H`` from the paper's formulas (Eqs. 3, 7, 9).

    ``M_i = m_i + (2/3) pi rho R_i^3 (1 + kappa R1^3 R2^3 / d^6)`` with ``kappa = 3`` (Eq. 3; also
    Eq. 9 in the ``"paper"`` variant) or ``3/4`` (Lamb's transverse value, variant ``"lamb"``);
    ``N_x = 2 pi rho R1^3 R2^3 / d^3`` and ``N_y = N_x / 2``.
    """
    config = _with_damping(config, damping)
    r = roles(config)
    sa, sb = config.spheres[r.driven], config.spheres[r.passive]
    d = math.dist(sa.position, sb.position)
    r6 = sa.R**3 * sb.R**3
    kappa = 3.0 if (r.along_line or config.variant == "paper") else 0.75
    M2 = sb.m + 2.0 / 3.0 * math.pi * config.rho * sb.R**3 * (1.0 + kappa * r6 / d**6)
    n_x = 2.0 * math.pi * config.rho * r6 / d**3
    n = n_x if r.along_line else -n_x / 2.0
    return ClosedForm(n=n, M2=M2, mu2=sb.mass.mu, k=sb.mass.k, c=sb.mass.damping)


def closed_form_transfer(
    config: SystemConfig, damping: float | None = None
) -> signal.TransferFunction:
    """``H(s) = n (mu2 s^2 + c s + k) / (M2 mu2 s^2 + (M2 + mu2)(c s + k))`` (module docstring)."""
    cf = closed_form_coefficients(config, damping)
    return signal.TransferFunction(cf.num, cf.den)


def zero_pole(config: SystemConfig) -> tuple[float, float]:
    """Undamped zero and pole of ``H`` (rad/s): ``sqrt(k / mu2)`` and
    ``sqrt(k (M2 + mu2) / (M2 mu2))``, the edges of the attraction band (Eqs. 4, 10)."""
    cf = closed_form_coefficients(config, 0.0)
    return math.sqrt(cf.k / cf.mu2), math.sqrt(cf.k * (cf.M2 + cf.mu2) / (cf.M2 * cf.mu2))


def attraction_band(
    config: SystemConfig, damping: float | None = 0.0
) -> tuple[float, float] | None:
    """Input frequencies (rad/s) at which the linear response makes the spheres attract.

    Along the line of centres (Eq. 4) that is where ``|phase(H)| > pi / 2`` (x1' and x2' more
    than a quarter period apart, ``[x1' x2'] < 0``); across it (Eq. 10) where
    ``|phase(H)| < pi / 2`` (within a quarter period, ``[y1' y2'] > 0``). Both are the interval
    where ``g(w^2) = (k - mu2 w^2)(B k - M2 mu2 w^2) + B c^2 w^2 < 0``, ``B = M2 + mu2``.
    Undamped (the default, ``damping=0.0``) its edges are the zero and the pole of ``H``,
    :func:`zero_pole`; otherwise the roots of the quadratic ``g``. ``damping=None`` keeps the
    configuration's own damping. Returns None when there is no such band.
    """
    cf = closed_form_coefficients(config, damping)
    if cf.k <= 0.0:
        return None
    if cf.c == 0.0:
        return zero_pole(config)
    B = cf.M2 + cf.mu2
    a2 = cf.M2 * cf.mu2**2
    beta = cf.k * cf.mu2 * (B + cf.M2) - B * cf.c**2
    c0 = B * cf.k**2
    disc = beta**2 - 4.0 * a2 * c0
    if beta <= 0.0 or disc <= 0.0:
        return None
    u_hi = (beta + math.sqrt(disc)) / (2.0 * a2)
    u_lo = c0 / (a2 * u_hi)
    return math.sqrt(u_lo), math.sqrt(u_hi)


def attraction(config: SystemConfig, phase: np.ndarray | float) -> np.ndarray | bool:
    """Whether a phase offset ``phase = arg(X2'/X1')`` (rad) attracts (Eq. 4 or Eq. 10)."""
    c = np.cos(phase)
    return c < 0 if roles(config).along_line else c > 0


def mean_radial_force(
    config: SystemConfig, w: np.ndarray | float, damping: float | None = None
) -> np.ndarray:
    """Leading-order period-averaged force on the passive sphere along the line of centres, per
    unit mean-square velocity ``[v1^2]`` of the driven sphere; positive = repulsion.

    From the linear response ``v2 = H v1`` (closed form) at input frequencies `w` (rad/s) and
    the configured separation ``d``: along the line (Eqs. 3, 4)
    ``6 pi rho R1^3 R2^3 / d^4 (|H| cos(phase) - (R1^3 + R2^3 |H|^2) / d^3)``, across it (Eqs. 9,
    10) ``-3 pi rho R1^3 R2^3 / d^4 (|H| cos(phase) + (2 kappa / 3)(R1^3 + R2^3 |H|^2) / d^3)``
    (``R1`` the driven sphere's radius). The first terms are Eqs. 4 and 10, the second the
    ``dM_i/dd`` self terms (module docstring). Mean forces of the internal masses vanish.
    """
    config = _with_damping(config, damping)
    r = roles(config)
    cf = closed_form_coefficients(config)
    sa, sb = config.spheres[r.driven], config.spheres[r.passive]
    d = math.dist(sa.position, sb.position)
    s = 1j * np.asarray(w, dtype=float)
    h = np.polyval(cf.num, s) / np.polyval(cf.den, s)
    cross = h.real  # |H| cos(phase)
    self_terms = (sa.R**3 + sb.R**3 * np.abs(h) ** 2) / d**3
    scale = math.pi * config.rho * sa.R**3 * sb.R**3 / d**4
    if r.along_line:
        return 6.0 * scale * (cross - self_terms)
    kappa = 3.0 if config.variant == "paper" else 0.75
    return -3.0 * scale * (cross + 2.0 * kappa / 3.0 * self_terms)


# --------------------------------------------------------------------------- shared reduction


def _eliminate(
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
        tol = _STRUCTURE_RTOL * max(kept, 1e-6 * np.abs(full).max(), 1e-300)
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


# --------------------------------------------------------------------------- reference side


@dataclass(frozen=True)
class _Point:
    """An 'input' frozen at one value, rate and acceleration: evaluates the EOM at a point."""

    s: float = 0.0
    sd: float = 0.0
    sdd: float = 0.0

    def value(self, t: float) -> float:
        return self.s

    def rate(self, t: float) -> float:
        return self.sd

    def accel(self, t: float) -> float:
        return self.sdd


def _reference_jacobians(config: SystemConfig, step: float = 1e-6):
    """``K, C, (g_s, g_sd, g_sdd)`` of the reference's accelerations at the rest state.

    Central differences of :class:`comparisons.reference` 's right-hand side (its sympy-derived
    Euler-Lagrange equations of Eqs. 3, 5, 7, 9, 12) in the state and in the commanded
    displacement, rate and acceleration.
    """
    r = roles(config)
    joint = mass_joint_name(config, r.driven)

    def model(inp: _Point):
        return reference.Equations(reference_system(config, {joint: inp}))

    m0 = model(_Point())
    nq = m0.nq
    y0 = np.zeros(2 * nq)
    y0[: m0.npos] = np.ravel(reference_positions(config))
    J = np.empty((nq, 2 * nq))
    for j in range(2 * nq):
        dy = np.zeros(2 * nq)
        dy[j] = step
        J[:, j] = (m0.rhs(0.0, y0 + dy)[nq:] - m0.rhs(0.0, y0 - dy)[nq:]) / (2 * step)
    gs = []
    for name in ("s", "sd", "sdd"):
        plus = model(_Point(**{name: step})).rhs(0.0, y0)[nq:]
        minus = model(_Point(**{name: -step})).rhs(0.0, y0)[nq:]
        gs.append((plus - minus) / (2 * step))
    return J[:, :nq], J[:, nq:], gs, m0


def analytic_transfer(
    config: SystemConfig, damping: float | None = None
) -> signal.TransferFunction:
    """``H(s) = X2'(s) / X1'(s)`` from the linearised reference Lagrangian (Sec. II.C, Eq. 7).

    The paper's ``X' = A X + B xi1`` with ``X = (x1, x2, xi2, x1', x2', xi2')`` and input ``xi1``
    (for the perpendicular configuration the y coordinates and ``eta``; the x motion decouples at
    linear order), linearised about the spheres at rest at their configured positions with both
    masses at 0, by central differences of :mod:`comparisons.reference` 's equations of motion
    (no MuJoCo). ``H = G_{x2' <- xi1} / G_{x1' <- xi1}``, biquadratic. `damping` overrides the
    compliant mass's damping ``c`` (Rayleigh, generalized force ``-c xi2'``).
    """
    config = _with_damping(config, damping)
    r = roles(config)
    K, C, (g_s, g_sd, g_sdd), m0 = _reference_jacobians(config)
    scale = np.abs(g_sdd).max()
    if max(np.abs(g_s).max(), np.abs(g_sd).max()) > _STRUCTURE_RTOL * scale:
        raise RuntimeError("reference: the commanded mass enters other than through xi1''")
    dim = m0.dim
    ax = 0 if r.axis == "x" else 1
    i_a, i_b = r.driven * dim + ax, r.passive * dim + ax
    j_b = m0.npos  # the only compliant displacement
    return _eliminate(K, C, g_sdd, i_a, i_b, j_b, "reference")


# --------------------------------------------------------------------------- MuJoCo side


@dataclass
class MujocoLinearisation:
    """Discrete one-step Jacobians of the MJCF model (with the fluid plugin) at the rest state.

    ``A`` (2 nv x 2 nv) and ``B`` (2 nv x nu) in MuJoCo's layout ``(dq, qvel)``; ``A`` from
    ``mjd_transitionFD``, ``B`` from full ``mj_step`` central differences (module docstring).
    ``joints``: joint names by dof (all joints are slides). ``timestep``: ``h``.
    """

    A: np.ndarray
    B: np.ndarray
    timestep: float
    joints: tuple[str, ...]
    roles: Roles
    mass_joint: str
    B_mjd: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def nv(self) -> int:
        return len(self.joints)

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``K = da/dq, C = da/dv, g = da/dctrl`` from Euler's velocity update (exact for it)."""
        nv, h = self.nv, self.timestep
        K = self.A[nv:, :nv] / h
        C = (self.A[nv:, nv:] - np.eye(nv)) / h
        g = self.B[nv:, 0] / h
        return K, C, g

    def indices(self) -> tuple[int, int, int]:
        """Dofs: the driven and the passive sphere (along the mass axis), the compliant mass."""
        r = self.roles
        return (
            self.joints.index(f"{r.axis}{r.driven + 1}"),
            self.joints.index(f"{r.axis}{r.passive + 1}"),
            self.joints.index(self.mass_joint),
        )


def mujoco_linearisation(
    config: SystemConfig, damping: float | None = None, eps: float = 1e-6
) -> MujocoLinearisation:
    """Linearise the compiled MJCF model of `config` with the fluid plugin installed.

    About qpos0 (spheres at their configured positions, masses at 0), qvel = 0, ctrl = 0. Euler
    with implicit joint damping disabled (module docstring); an RK4 config is linearised with
    Euler (``mjd_transitionFD`` does not support RK4; the continuous Jacobians are the same).
    """
    config = _with_damping(config, damping)
    r = roles(config)
    if config.integrator != "euler":
        config = replace(config, integrator="euler")
    model = builder.build_model(config)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    if model.nu != 1:
        raise ValueError(f"{config.name}: expected one servo, got {model.nu}")
    for j in range(model.njnt):
        if int(model.jnt_type[j]) != mujoco.mjtJoint.mjJNT_SLIDE:
            raise ValueError(f"{config.name}: expected slide joints only")
    joints = tuple(model.joint(j).name for j in range(model.njnt))
    nv = model.nv
    nx = 2 * nv
    data = mujoco.MjData(model)
    A = np.zeros((nx, nx))
    B_mjd = np.zeros((nx, model.nu))
    B = np.zeros((nx, model.nu))
    with hydro_plugin.installed(model):
        mujoco.mj_forward(model, data)
        mujoco.mjd_transitionFD(model, data, eps, True, A, B_mjd, None, None)
        q0 = data.qpos.copy()
        for a in range(model.nu):
            ends = []
            for sign in (1.0, -1.0):
                d = mujoco.MjData(model)
                d.ctrl[a] = sign * eps
                mujoco.mj_step(model, d)
                dq = np.zeros(nv)
                mujoco.mj_differentiatePos(model, dq, 1.0, q0, d.qpos)
                ends.append(np.concatenate([dq, d.qvel]))
            B[:, a] = (ends[0] - ends[1]) / (2.0 * eps)
    return MujocoLinearisation(
        A=A,
        B=B,
        timestep=float(model.opt.timestep),
        joints=joints,
        roles=r,
        mass_joint=mass_joint_name(config, r.passive),
        B_mjd=B_mjd,
    )


def mujoco_transfer(
    config: SystemConfig, damping: float | None = None, eps: float = 1e-6
) -> signal.TransferFunction:
    """``H(s) = X2'(s) / X1'(s)`` of the MJCF model with the fluid plugin (cf. Figs. 3, 4, 7).

    Linearised by :func:`mujoco_linearisation` (``mjd_transitionFD``, step `eps`), converted to
    continuous time through Euler's velocity update and reduced with the servo in the loop by
    eliminating the control (module docstring): the result is the ratio of the ctrl -> x2' and
    ctrl -> x1' transfer functions, in which the servo dynamics cancel. `damping` overrides the
    compliant mass's joint damping.
    """
    lin = mujoco_linearisation(config, damping, eps)
    K, C, g = lin.continuous()
    return _eliminate(K, C, g, *lin.indices(), f"{config.name} (MuJoCo)")


def mujoco_frequency_response(
    config: SystemConfig,
    w: np.ndarray,
    damping: float | None = None,
    eps: float = 1e-6,
    conversion: str = "euler",
) -> np.ndarray:
    """``G_{x2' <- ctrl}(jw) / G_{x1' <- ctrl}(jw)`` from the full linearised MuJoCo model.

    The brute-force counterpart of :func:`mujoco_transfer` (no reduction), for cross-checks.
    `conversion`: ``"euler"`` (continuous Jacobians from Euler's update, as mujoco_transfer),
    ``"logm"`` (``logm`` of the augmented ``[[A, B], [0, 1]]`` divided by ``h``: zero-order-hold
    inverse), or ``"discrete"`` (the discrete system at ``z = exp(j w h)``).
    """
    lin = mujoco_linearisation(config, damping, eps)
    nv, h = lin.nv, lin.timestep
    nx = 2 * nv
    i_a, i_b, _ = lin.indices()
    w = np.asarray(w, dtype=float)
    if conversion == "euler":
        K, C, g = lin.continuous()
        Ac = np.block([[np.zeros((nv, nv)), np.eye(nv)], [K, C]])
        Bc = np.concatenate([np.zeros(nv), g])
        points, Am, Bm = 1j * w, Ac, Bc
    elif conversion == "logm":
        aug = np.zeros((nx + 1, nx + 1))
        aug[:nx, :nx] = lin.A
        aug[:nx, nx] = lin.B[:, 0]
        aug[nx, nx] = 1.0
        L = scipy.linalg.logm(aug).real / h
        points, Am, Bm = 1j * w, L[:nx, :nx], L[:nx, nx]
    elif conversion == "discrete":
        points, Am, Bm = np.exp(1j * w * h), lin.A, lin.B[:, 0]
    else:
        raise ValueError(f"conversion must be 'euler', 'logm' or 'discrete', got {conversion!r}")
    eye = np.eye(nx)
    X = np.array([np.linalg.solve(p * eye - Am, Bm) for p in points])
    return X[:, nv + i_b] / X[:, nv + i_a]


# --------------------------------------------------------------------------- Bode and crossings


def _as_tf(tf) -> signal.TransferFunction:
    if isinstance(tf, signal.TransferFunction):
        return tf
    if isinstance(tf, signal.lti):
        return tf.to_tf()
    raise TypeError(f"expected a scipy.signal lti / TransferFunction, got {type(tf).__name__}")


def phase_of(h: np.ndarray) -> np.ndarray:
    """Unwrapped phase (rad) of a frequency response sampled in increasing frequency.

    A response that is exactly real and negative has phase +pi (not -pi); the first sample is in
    (-pi, pi] (within 1e-9 of -pi counts as +pi); continuity decides the rest.
    """
    h = np.asarray(h, dtype=complex)
    h = h.real + 1j * (h.imag + 0.0)  # -0.0 + 0.0 = +0.0: real negative values get +pi
    phase = np.unwrap(np.angle(h))
    if phase.size and phase[0] <= -math.pi + 1e-9:
        phase = phase + 2.0 * math.pi
    return phase


def bode(tf, w) -> tuple[np.ndarray, np.ndarray]:
    """``(|H(jw)|, arg H(jw))`` at the frequencies `w` (rad/s): absolute magnitude (not dB) and
    unwrapped phase in rad (:func:`phase_of`)."""
    tf = _as_tf(tf)
    s = 1j * np.asarray(w, dtype=float)
    h = np.polyval(tf.num, s) / np.polyval(tf.den, s)
    return np.abs(h), phase_of(h)


def quarter_period_crossings(
    tf, w_min: float = 1e-3, w_max: float = 1e3, n: int = 20001
) -> np.ndarray:
    """Frequencies (rad/s) in ``[w_min, w_max]`` where ``|arg H(jw)|`` crosses ``pi / 2``.

    Numerically: sign changes of ``Re(num(jw) conj(den(jw)))`` (the sign of ``cos arg H``,
    continuous through the undamped zero and pole where the phase jumps by pi) on a log grid of
    `n` points, refined with Brent's method. Tangencies are not reported.
    """
    tf = _as_tf(tf)

    def f(w: float) -> float:
        s = 1j * w
        return float((np.polyval(tf.num, s) * np.conj(np.polyval(tf.den, s))).real)

    grid = np.geomspace(w_min, w_max, n)
    values = np.array([f(w) for w in grid])
    out = []
    for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        out.append(optimize.brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-14))
    out.extend(grid[values == 0.0])
    return np.sort(np.array(out, dtype=float))


# --------------------------------------------------------------------------- plotting


@dataclass(frozen=True)
class BodeCurve:
    """One curve of a Bode plot: frequencies (rad/s), magnitude (absolute), phase (rad), style."""

    label: str
    w: np.ndarray
    mag: np.ndarray
    phase: np.ndarray
    style: Mapping[str, object] = field(default_factory=dict)

    @classmethod
    def of(cls, label: str, tf, w, **style: object) -> BodeCurve:
        """The curve of transfer function `tf` at `w`."""
        w = np.asarray(w, dtype=float)
        mag, phase = bode(tf, w)
        return cls(label, w, mag, phase, dict(style))


def paper_curves(config: SystemConfig, w=None, damping: float | None = None) -> list[BodeCurve]:
    """MuJoCo (solid) and analytic (dashed) curves of `config`, as in Figs. 3, 4, 7."""
    w = np.geomspace(0.1, 10.0, 2001) if w is None else np.asarray(w, dtype=float)
    return [
        BodeCurve.of("MuJoCo", mujoco_transfer(config, damping), w, color="C0", linestyle="-"),
        BodeCurve.of(
            "analytic (reference)",
            analytic_transfer(config, damping),
            w,
            color="C1",
            linestyle="--",
        ),
    ]


def plot_bode(
    ax_mag,
    ax_phase,
    curves: Iterable[BodeCurve],
    band: tuple[float, float] | None = None,
) -> None:
    """Draw magnitude (absolute, log-x) and phase (rad, log-x) of `curves`, shading `band`.

    In the style of Figs. 3, 4 and 7: pass :func:`paper_curves` (MuJoCo solid, analytic dashed)
    and :func:`attraction_band`. The quarter-period lines ``phase = +-pi/2`` are dotted. An
    undamped pole makes ``|H|`` unbounded; the magnitude axis is clipped to the 98th percentile
    of the curves (times 1.5) when the maximum exceeds it.
    """
    curves = list(curves)
    mags = np.concatenate([c.mag[np.isfinite(c.mag)] for c in curves]) if curves else np.ones(1)
    phases = np.concatenate([c.phase for c in curves]) if curves else np.zeros(1)
    for c in curves:
        ax_mag.plot(c.w, c.mag, label=c.label, **c.style)
        ax_phase.plot(c.w, c.phase, label=c.label, **c.style)
    for ax in (ax_mag, ax_phase):
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
        if band is not None:
            label = "attraction band" if ax is ax_mag else None
            ax.axvspan(*band, color="0.88", zorder=0, label=label)
    top = float(np.percentile(mags, 98)) * 1.5
    if mags.size and mags.max() > top > 0:
        ax_mag.set_ylim(0.0, top)
    else:
        ax_mag.set_ylim(bottom=0.0)
    for y in (-math.pi / 2, math.pi / 2):
        ax_phase.axhline(y, color="0.4", linestyle=":", linewidth=0.8)
    lo = math.floor(min(phases.min(), -math.pi / 2) / (math.pi / 2))
    hi = math.ceil(max(phases.max(), math.pi / 2) / (math.pi / 2))
    ticks = [i * math.pi / 2 for i in range(lo, hi + 1)]
    ax_phase.set_yticks(ticks, [_pi_label(i) for i in range(lo, hi + 1)])
    ax_mag.set_ylabel("|X2'/X1'|")
    ax_phase.set_ylabel("phase (rad)")
    ax_phase.set_xlabel("input frequency (rad/s)")
    ax_mag.legend(loc="best", fontsize="small")


def _pi_label(i: int) -> str:
    """Label of i * pi / 2."""
    if i == 0:
        return "0"
    num, den = (i, 2) if i % 2 else (i // 2, 1)
    sign = "-" if num < 0 else ""
    num = abs(num)
    body = "\u03c0" if num == 1 else f"{num}\u03c0"
    return f"{sign}{body}" if den == 1 else f"{sign}{body}/2"
