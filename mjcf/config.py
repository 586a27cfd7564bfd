"""The configuration of a coupled-sphere model: spheres, internal masses, fluid, numerics.

Plain data (:class:`SystemConfig` and its parts) with the checks that name the offending sphere
or field; :mod:`mjcf.builder` turns a configuration into MJCF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from mjcf.schema import VARIANTS, isolated_added_mass

#: Fraction of the sphere radius taken by the (visual) internal mass; the mass's joint range
#: keeps it inside its sphere: |xi| <= (1 - MASS_RADIUS_FRACTION) * R.
MASS_RADIUS_FRACTION = 0.15

#: Natural frequency omega (rad/s) of the commanded-mass position servos, a physical parameter
#: of the model (``SystemConfig.servo_omega``), independent of the timestep, and their damping
#: ratio. With velocity feed-forward (``mjcf.builder.servo_ctrl``) the tracking error is about
#: |xi''| / omega^2. 500 rad/s is omega h = 0.25 at the default timestep.
DEFAULT_SERVO_OMEGA = 500.0
SERVO_DAMPING_RATIO = 1.0

#: Default timestep (its accuracy against the reference: tests/test_agreement.py).
DEFAULT_TIMESTEP = 5e-4
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4}


def servo_stability_limit(integrator: str, damping_ratio: float = SERVO_DAMPING_RATIO) -> float:
    """Largest omega h at which an isolated servo mode x'' = -omega^2 x - 2 zeta omega x' is
    stable under MuJoCo's explicit `integrator`.

    MuJoCo's Euler is semi-implicit (v+ = v + h a, q+ = q + h v+) with the actuator's damping
    explicit: its step matrix has det 1 - 2 zeta a and trace 2 - a^2 - 2 zeta a (a = omega h),
    stable for a < 2 / (zeta + sqrt(1 + zeta^2)): 2 for an undamped servo, 2 (sqrt 2 - 1) =
    0.83 for the critically damped one. RK4 multiplies each mode by R(z) = 1 + z + z^2/2 + z^3/6
    + z^4/24 at z = a (-zeta +- i sqrt(1 - zeta^2)): |R| <= 1 up to a = 2.83 (undamped) or 2.79
    (critically damped, the real root of z^3 + 4 z^2 + 12 z + 24). Keep omega h well below it:
    the step's own error in the servo mode grows as (omega h)^(order + 1).
    """
    zeta = float(damping_ratio)
    if not (math.isfinite(zeta) and zeta >= 0):
        raise ValueError(f"damping_ratio must be >= 0, got {damping_ratio!r}")
    if integrator == "euler":
        return 2.0 / (zeta + math.sqrt(1.0 + zeta * zeta))
    if integrator != "rk4":
        raise ValueError(f"integrator {integrator!r}: expected one of {sorted(INTEGRATORS)}")
    # the smallest a > 0 with |R(a lam)|^2 = 1 (lam the mode's eigenvalue over omega, on the
    # upper half: the modes are a conjugate pair or, for zeta >= 1, two real values)
    lam = (
        complex(-zeta, math.sqrt(1.0 - zeta * zeta))
        if zeta < 1
        else -zeta - math.sqrt(zeta * zeta - 1.0)
    )
    R = np.polynomial.Polynomial([1.0, lam, lam**2 / 2, lam**3 / 6, lam**4 / 24])
    coef = (R * np.polynomial.Polynomial(np.conj(R.coef)) - 1.0).coef.real
    k = 1  # divide out the root a = 0 (of multiplicity 6 when zeta = 0)
    while abs(coef[k]) < 1e-12:
        k += 1
    roots = np.polynomial.Polynomial(coef[k:]).roots()
    return float(min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0))


@dataclass(frozen=True)
class InternalMassConfig:
    """An internal mass mu on a slider along an inertial axis ("x" for xi, "y" for eta)."""

    mu: float
    axis: str = "x"
    commanded: bool = True
    k: float = 0.0  # spring stiffness of a compliant mass (joint stiffness), Eq. 7
    damping: float = 0.0  # viscous damping of a compliant mass (joint damping)


@dataclass(frozen=True)
class SphereConfig:
    """One fluid sphere: radius R, shell mass m, initial centre, translation axes, internal mass."""

    R: float
    m: float
    position: tuple[float, float]
    mass: InternalMassConfig
    axes: tuple[str, ...] = ("x",)


@dataclass(frozen=True)
class SystemConfig:
    """A whole model: fluid density and coefficient variant, spheres, numerics."""

    name: str
    rho: float
    spheres: tuple[SphereConfig, ...]
    variant: str = "paper"
    timestep: float = DEFAULT_TIMESTEP
    integrator: str = "euler"
    servo_omega: float = DEFAULT_SERVO_OMEGA  # rad/s, the commanded-mass servos' frequency

    def with_sphere(self, index: int, **changes: object) -> SystemConfig:
        """A copy with sphere `index` changed (fields of SphereConfig or, prefixed, of its mass).

        ``with_sphere(1, R=1.5, mass_k=30)`` sets sphere 2's radius and its mass's stiffness.
        """
        sphere = self.spheres[index]
        mass_changes = {k[5:]: v for k, v in changes.items() if k.startswith("mass_")}
        sphere_changes = {k: v for k, v in changes.items() if not k.startswith("mass_")}
        sphere = replace(sphere, mass=replace(sphere.mass, **mass_changes), **sphere_changes)
        spheres = list(self.spheres)
        spheres[index] = sphere
        return replace(self, spheres=tuple(spheres))


def check_config(config: SystemConfig) -> None:
    """Raise ValueError naming the offending sphere or field of `config`."""
    if not (math.isfinite(config.rho) and config.rho > 0):
        raise ValueError(f"{config.name}: fluid density rho must be positive, got {config.rho!r}")
    if config.variant not in VARIANTS:
        raise ValueError(f"{config.name}: unknown variant {config.variant!r}; expected {VARIANTS}")
    if config.integrator not in INTEGRATORS:
        raise ValueError(
            f"{config.name}: the builder writes integrator {sorted(INTEGRATORS)}, not "
            f"{config.integrator!r} (the fluid plugin also runs MuJoCo's implicit and "
            f"implicitfast: set model.opt.integrator after building)"
        )
    if not config.timestep > 0:
        raise ValueError(f"{config.name}: timestep must be positive, got {config.timestep!r}")
    for i, s in enumerate(config.spheres, start=1):
        where = f"{config.name}: sphere{i}"
        if not (math.isfinite(s.R) and s.R > 0):
            raise ValueError(f"{where}: radius R must be positive, got {s.R!r}")
        if not s.m >= 0:
            raise ValueError(f"{where}: shell mass m must be >= 0, got {s.m!r}")
        if not s.mass.mu > 0:
            raise ValueError(f"{where}: internal mass mu must be positive, got {s.mass.mu!r}")
        if s.mass.axis not in ("x", "y"):
            raise ValueError(f"{where}: internal-mass axis must be 'x' or 'y', got {s.mass.axis!r}")
        if s.mass.k < 0 or s.mass.damping < 0:
            raise ValueError(f"{where}: spring stiffness and damping must be >= 0")
        if not s.axes or any(a not in ("x", "y") for a in s.axes):
            raise ValueError(f"{where}: translation axes must be a non-empty subset of ('x', 'y')")
    for i, a in enumerate(config.spheres):
        for j in range(i + 1, len(config.spheres)):
            b = config.spheres[j]
            dist = math.dist(a.position, b.position)
            if not dist >= a.R + b.R:  # touching is a valid start: coefficients hold at contact
                raise ValueError(
                    f"{config.name}: sphere{i + 1} and sphere{j + 1} overlap at start "
                    f"(distance {dist:g} < R{i + 1} + R{j + 1} = {a.R + b.R:g})"
                )
    _check_servo(config)


def servo_detuning(config: SystemConfig) -> float:
    """Upper bound, over every separation, on beta = m_eff / (inertia of a servo mode).

    The builder sets each servo's gains from its mass's reduced inertia against its isolated
    sphere, m_eff = mu M / (mu + M) with M = m + (2/3) pi rho R^3, so kp = m_eff omega^2 and kv
    = 2 zeta m_eff omega. The fluid couples the spheres (Eqs. 3, 9), so the servo coordinates see
    the inertia M_e = Mu - Mu (A + Mu)^-1 Mu (the spheres eliminated, A their inertia with the
    fluid's, Mu the commanded masses). As kv / kp is the same for every servo, the servos'
    modes decouple exactly in the eigenvectors of (diag(m_eff), M_e): mode k has natural
    frequency omega sqrt(beta_k) and damping ratio zeta sqrt(beta_k). The fluid's pair blocks
    have norm N = 2 pi rho R_i^3 R_j^3 / d^3, largest at contact d = R_i + R_j, and its self terms
    are positive, so A >= lam diag(M) with lam = 1 - max_i sum_j N_ij / sqrt(M_i M_j) (block
    Gershgorin; 5/8 for two equal massless shells) and beta <= (lam M + mu) / (lam (M + mu)).
    (The bound is the linearization at rest; the fluid's velocity terms are slow against omega.)
    """
    M = [s.m + isolated_added_mass(config.rho, s.R) for s in config.spheres]
    coupling = 0.0
    for i, a in enumerate(config.spheres):
        row = 0.0
        for j, b in enumerate(config.spheres):
            if j != i:
                N = 2.0 * math.pi * config.rho * (a.R * b.R) ** 3 / (a.R + b.R) ** 3
                row += N / math.sqrt(M[i] * M[j])
        coupling = max(coupling, row)
    # Gershgorin's bound needs lam > 0: true for up to two touching neighbours of equal size;
    # beyond that it is floored (the check is then an estimate)
    lam = max(1.0 - coupling, 0.1)
    beta = 1.0
    for s, Mi in zip(config.spheres, M, strict=True):
        if s.mass.commanded and s.mass.axis in s.axes:
            beta = max(beta, (lam * Mi + s.mass.mu) / (lam * (Mi + s.mass.mu)))
    return beta


def max_servo_omega_h(config: SystemConfig) -> float:
    """Largest omega h at which every servo mode of `config` is stable at every separation:
    the isolated limit of the fastest mode (frequency omega sqrt(beta), damping ratio zeta
    sqrt(beta), beta = :func:`servo_detuning`), servo_stability_limit(zeta sqrt(beta)) /
    sqrt(beta). For the paper's line model (mu = 5, R = 2) 0.74 (Euler) and 1.82 (RK4)."""
    root = math.sqrt(servo_detuning(config))
    return servo_stability_limit(config.integrator, SERVO_DAMPING_RATIO * root) / root


def _check_servo(config: SystemConfig) -> None:
    """servo_omega must be positive, and omega h within the servos' stability."""
    omega, h = config.servo_omega, config.timestep
    if not (isinstance(omega, (int, float)) and math.isfinite(omega) and omega > 0):
        raise ValueError(f"{config.name}: servo_omega must be positive (rad/s), got {omega!r}")
    if not any(s.mass.commanded for s in config.spheres):
        return
    allowed = max_servo_omega_h(config)
    if omega * h > allowed:
        raise ValueError(
            f"{config.name}: servo_omega * timestep = {omega:g} rad/s * {h:g} s = {omega * h:.3g} "
            f"makes the commanded-mass servos unstable under {config.integrator}: it must be at "
            f"most {allowed:.3g} (the isolated servo's limit "
            f"{servo_stability_limit(config.integrator):.3g}, lowered by the fluid's coupling of "
            f"the servos); lower servo_omega or the timestep"
        )


def sphere_positions(config: SystemConfig) -> np.ndarray:
    """Initial sphere centres of `config`, shape (n, 2)."""
    return np.array([s.position for s in config.spheres], dtype=float)
