"""The paper's four configurations (Secs. II-III, Figs. 2-10) as :class:`SystemConfig` factories."""

from __future__ import annotations

from mjcf.config import InternalMassConfig, SphereConfig, SystemConfig


def _pair(
    R: tuple[float, float],
    m: tuple[float, float],
    positions: tuple[tuple[float, float], tuple[float, float]],
    masses: tuple[InternalMassConfig, InternalMassConfig],
    axes: tuple[str, ...],
) -> tuple[SphereConfig, SphereConfig]:
    return tuple(
        SphereConfig(R=R[i], m=m[i], position=positions[i], mass=masses[i], axes=axes)
        for i in range(2)
    )  # type: ignore[return-value]


def line(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (5.0, 5.0),
    x0: tuple[float, float] = (-4.0, 4.0),
    **numerics: object,
) -> SystemConfig:
    """Sec. II.B, Fig. 2: two spheres on the x axis, both internal masses xi1, xi2 commanded."""
    masses = (InternalMassConfig(mu[0]), InternalMassConfig(mu[1]))
    spheres = _pair(R, m, ((x0[0], 0.0), (x0[1], 0.0)), masses, ("x",))
    return SystemConfig(name="line", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


def line_compliant(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (5.0, 5.0),
    k: float = 45.0,
    damping: float = 0.0,
    x0: tuple[float, float] = (-4.0, 4.0),
    **numerics: object,
) -> SystemConfig:
    """Sec. II.C, Figs. 3-5: xi1 commanded, xi2 held by a spring of stiffness k (Eq. 7)."""
    masses = (
        InternalMassConfig(mu[0]),
        InternalMassConfig(mu[1], commanded=False, k=k, damping=damping),
    )
    spheres = _pair(R, m, ((x0[0], 0.0), (x0[1], 0.0)), masses, ("x",))
    return SystemConfig(name="line_compliant", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


def perpendicular(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (20.0, 20.0),
    k: float = 30.0,
    damping: float = 0.0,
    positions: tuple[tuple[float, float], tuple[float, float]] = ((-4.0, 0.0), (4.0, 0.0)),
    **numerics: object,
) -> SystemConfig:
    """Sec. III.A, Figs. 7-8: spheres free in the plane, eta1 commanded and eta2 on a spring."""
    masses = (
        InternalMassConfig(mu[0], axis="y"),
        InternalMassConfig(mu[1], axis="y", commanded=False, k=k, damping=damping),
    )
    spheres = _pair(R, m, positions, masses, ("x", "y"))
    return SystemConfig(name="perpendicular", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


def planar(
    rho: float = 1.0,
    R: tuple[float, float] = (2.0, 2.0),
    m: tuple[float, float] = (0.0, 0.0),
    mu: tuple[float, float] = (5.0, 5.0),
    positions: tuple[tuple[float, float], tuple[float, float]] = ((-4.0, -4.0), (4.0, 4.0)),
    **numerics: object,
) -> SystemConfig:
    """Sec. III.B, Fig. 10: spheres free in the plane, both masses commanded along inertial x."""
    masses = (InternalMassConfig(mu[0]), InternalMassConfig(mu[1]))
    spheres = _pair(R, m, positions, masses, ("x", "y"))
    return SystemConfig(name="planar", rho=rho, spheres=spheres, **numerics)  # type: ignore[arg-type]


#: The paper's four configurations, by model name.
PAPER_MODELS = {
    "line": line,
    "line_compliant": line_compliant,
    "perpendicular": perpendicular,
    "planar": planar,
}
