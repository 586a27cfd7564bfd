"""The averaged model's two spheres, Lamb's coefficients at a separation, the velocity Hessian.

Sphere ``i`` has radius ``R_i``, shell mass ``m_i`` and internal mass ``mu_i`` on a slider along
the inertial unit axis ``u_i`` (``"x"`` -> (1, 0), ``"y"`` -> (0, 1)); the fluid has density
``rho``. ``M_i`` is the **isolated** effective mass ``m_i + (2/3) pi rho R_i^3`` (the
d -> infinity limit of the ``M_i`` of Eq. 3) and ``a_i = mu_i / (mu_i + M_i)`` the gain of Eq. 6.
``d = |c_2 - c_1|``, ``e = (c_2 - c_1) / d`` points from sphere 1 to sphere 2 and ``n`` is ``e``
turned by +90 degrees. Every coefficient (``M_i(d)`` along and across the line of centres,
``N_x``, ``N_y``, the mean forces of Eqs. 4 and 10) is :mod:`hydro_plugin.kernel`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from comparisons.inputs import Input
from hydro_plugin import kernel
from mjcf.builder import SystemConfig, mass_joint_name

_AXES = {"x": (1.0, 0.0), "y": (0.0, 1.0)}


@dataclass(frozen=True)
class Sphere:
    """One sphere of the averaged model (module docstring)."""

    R: float
    M: float  # isolated effective mass m + (2/3) pi rho R^3
    mu: float
    a: float  # Eq. 6 gain mu / (mu + M)
    u: np.ndarray  # inertial slider axis (dim components)
    input: Input | None
    joint: str
    k: float
    c: float


@dataclass(frozen=True)
class System:
    """The two spheres, the fluid and the start positions ``p0`` (2, dim)."""

    rho: float
    variant: str
    dim: int
    spheres: tuple[Sphere, Sphere]
    p0: np.ndarray  # (2, dim)

    @property
    def contact(self) -> float:
        return self.spheres[0].R + self.spheres[1].R

    def mean_force_x(self, d: float, mean_product: float) -> float:
        """Eq. 4 at separation ``d`` for the mean product ``[x1' x2']`` (> 0: repulsion)."""
        return kernel.mean_force_x(
            self.rho, self.spheres[0].R, self.spheres[1].R, d, float(mean_product)
        )

    def mean_force_y(self, d: float, mean_product: float) -> float:
        """Eq. 10 at separation ``d`` for the mean product ``[y1' y2']`` (> 0: attraction)."""
        return kernel.mean_force_y(
            self.rho, self.spheres[0].R, self.spheres[1].R, d, float(mean_product)
        )


def build_system(config: SystemConfig, inputs: Mapping[str, Input]) -> System:
    """The :class:`System` of a two-sphere configuration driven by ``inputs`` (joint -> input)."""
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
        M = s.m + kernel.added_mass(float(config.rho), float(s.R))
        spheres.append(
            Sphere(
                R=float(s.R),
                M=M,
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
    return System(
        rho=float(config.rho), variant=config.variant, dim=dim, spheres=tuple(spheres), p0=p0
    )


def frame(r: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """``(d, e, n)`` of a separation vector (``n`` is empty on the line)."""
    d = float(np.linalg.norm(r))
    e = r / d
    n = np.array([-e[1], e[0]]) if e.size == 2 else np.zeros(0)
    return d, e, n


@dataclass(frozen=True)
class Coefficients:
    """Eq. 3 / Eq. 9 coefficients at separation ``d`` and their ``d``-derivatives."""

    Mx: tuple[float, float]  # M_i(d) along the line of centres (Eq. 3)
    My: tuple[float, float]  # M_i'(d) across it (Eq. 9; "lamb" variant: self term 3/4)
    Nx: float
    Ny: float
    dMx: tuple[float, float]
    dMy: tuple[float, float]
    dNx: float
    dNy: float


def _exact_blocks(rho: float, R1: float, R2: float, d: float, code: int) -> tuple:
    """pair_blocks' numbers from the converged coefficients (variant "exact")."""
    from hydro_plugin.exact import exact_pair_blocks

    return exact_pair_blocks(rho, R1, R2, d)


def coefficients(system: System, d: float) -> Coefficients:
    """The kernel's pair blocks at ``d``, read as Eq. 3 / Eq. 9 coefficients.

    :func:`hydro_plugin.kernel.pair_blocks` gives each block as ``phi I + psi e e^T``: the self
    blocks have ``phi = beta_i`` (across) and ``phi + psi = alpha_i`` (along the line of
    centres), the coupling ``phi = N_y`` and ``phi + psi = -N_x``; with their ``d``-derivatives.
    """
    s1, s2 = system.spheres
    code = kernel.VARIANT_CODES[system.variant]
    blocks = kernel.pair_blocks if code != kernel.EXACT else _exact_blocks
    p1, p2, pc, q1, q2, qc, dp1, dp2, dpc, dq1, dq2, dqc = blocks(
        float(system.rho), float(s1.R), float(s2.R), float(d), code
    )
    return Coefficients(
        Mx=(s1.M + p1 + q1, s2.M + p2 + q2),
        My=(s1.M + p1, s2.M + p2),
        Nx=-(pc + qc),
        Ny=pc,
        dMx=(dp1 + dq1, dp2 + dq2),
        dMy=(dp1, dp2),
        dNx=-(dpc + dqc),
        dNy=dpc,
    )


def hessian(system: System, r: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Velocity Hessian ``A`` of Eq. 3/12 + Eq. 5/15 (masses riding along) and ``dA/dr_c``.

    ``A`` is ``(2 dim, 2 dim)`` for the sphere velocities ``(v_1, v_2)``:
    ``A_ii = M_i^x E + M_i^y (I - E) + mu_i I`` and ``A_12 = -N_x E + N_y (I - E)`` with
    ``E = e e^T``. It depends on ``r = c_2 - c_1`` only (``dA/dc_1 = -dA/dr``).
    """
    dim = system.dim
    d, e, _ = frame(r)
    co = coefficients(system, d)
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


def mass_coupling(system: System) -> np.ndarray:
    """``B`` with ``dT/dv = A v + B xi'``: column ``j`` is ``mu_j u_j`` in sphere ``j``'s block."""
    dim = system.dim
    B = np.zeros((2 * dim, 2))
    for j, s in enumerate(system.spheres):
        B[j * dim : (j + 1) * dim, j] = s.mu * s.u
    return B
