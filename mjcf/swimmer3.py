"""The collinear three-sphere swimmer (issue 10, items 6(d) and 9), built with `mujoco.MjSpec`.

Three fluid spheres (radius R, shell mass m, density rho; no internal masses) on the x axis, with
no external force. The middle sphere ``sphere2`` translates on the slide joint ``x`` (its world
x coordinate). Its neighbours are child bodies of it on slide joints *relative* to it: ``d12``
moves ``sphere1`` along -x and ``d23`` moves ``sphere3`` along +x, each with ``ref`` equal to the
rest distance, so ``qpos`` of ``d12`` / ``d23`` *is* the centre distance d12 / d23. The sphere
centres are then ``x - d12``, ``x``, ``x + d23``, and the mean of the three (the swimmer's
centre) is ``x + (d23 - d12) / 3``.

The stroke joints are driven by MuJoCo position servos ``servo_d12`` / ``servo_d23`` whose gains
are physical: a natural frequency ``omega`` (rad/s) and damping ratio ``zeta``, independent of
the timestep. With the stroke inertia ``m_s`` (:func:`stroke_inertia`) the servo is
``kp = m_s omega^2``, ``kv = 2 zeta m_s omega``; driven with velocity feed-forward
(:func:`mjcf.builder.servo_ctrl`) it lags the stroke by about ``|d''| / omega^2``. The servos'
``ctrlrange`` is the safe stroke range :data:`SAFE_RANGE` (the spheres never touch: R1 + R2 = 2).

Contacts are off (``contype = conaffinity = 0``): neighbours are parent and child, which MuJoCo
would not collide anyway, the two end spheres are separated by the middle one, and the safe
range keeps every pair apart. Each sphere carries its ballast (:func:`mjcf.builder.add_ballast`,
the isolated added mass (2/3) pi rho R^3 as a point mass at the centre), as in the paper's
models. The shipped ``mjcf/swimmer3.xml`` is :func:`to_xml` with the defaults
(``scripts/generate_mjcf.py`` writes it; a test checks it).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from mjcf.builder import add_ballast, exact_xml
from mjcf.config import INTEGRATORS
from mjcf.fluid import declare_fluid, tag_fluid_sphere
from mjcf.schema import isolated_added_mass

NAME = "swimmer3"
#: Rest centre distance of the stroke joints (their ``ref``): the stroke is 3 +- 0.5.
REST_DISTANCE = 3.0
#: Safe range of the centre distances (servo ``ctrlrange``): spheres of R = 1 touch at 2.
SAFE_RANGE = (2.2, 3.8)
#: Stroke servos: natural frequency (rad/s) and damping ratio (critical). The shipped model is
#: made for the dm_control task, whose servo targets step at every control step: a stiffer servo
#: answers a step with a faster transient, which RK4 must resolve: the scripted stroke of
#: scripts/swimmer3_baseline.py swims 30 % too far at omega = 500 rad/s and h = 1e-3, and
#: changes by 4e-5 (relative) from h = 1e-3 to 2.5e-4 at omega = 100 rad/s. Smooth tracking with
#: velocity feed-forward lags by about |d''| / omega^2, which changes the displacement per
#: stroke cycle by about 2.2 / omega^2 (relative): comparisons/scenarios/swimmer.py runs at
#: 500 rad/s and shows the convergence.
SERVO_OMEGA = 100.0
SERVO_DAMPING_RATIO = 1.0
#: Default timestep and integrator (omega h = 0.05).
TIMESTEP = 5e-4
INTEGRATOR = "rk4"

_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
_COLOURS = ([0.9, 0.5, 0.3, 0.5], [0.3, 0.5, 0.9, 0.5], [0.9, 0.5, 0.3, 0.5])


def stroke_inertia(rho: float = 1.0, R: float = 1.0, shell: float = 1.0) -> float:
    """Inertia m_s seen by a stroke joint: an end sphere (shell plus isolated added mass,
    M = m + (2/3) pi rho R^3) against the other two held together, M (2M) / (3M) = (2/3) M.

    It sets the servo gains only (the fluid's configuration-dependent inertia changes it by a few
    per cent, which the velocity feed-forward makes irrelevant to the tracking)."""
    return 2.0 / 3.0 * (shell + isolated_added_mass(rho, R))


#: Fraction of the stability limit (:func:`servo_stability_limit`) allowed for omega h. The
#: fluid's inertia (Lamb's terms, Eq. 3) raises the stroke inertia's eigenvalues (the fast
#: mode's from M/3 to 0.35-0.42 M over the safe range), so the isolated spheres' modes bound
#: the stable step; the margin keeps the step's own error in the servo modes small.
STABILITY_MARGIN = 0.65


def stroke_modes(damping_ratio: float = SERVO_DAMPING_RATIO) -> tuple[tuple[float, float], ...]:
    """(Omega / omega, zeta') of the two stroke modes of servo-held isolated spheres.

    With x eliminated by zero momentum, three equal inertias M have the stroke inertia
    M [[2/3, 1/3], [1/3, 2/3]] in (d12', d23'): eigenvalues M (breathing, d12 = d23) and M / 3
    (d12 = -d23). Against kp = m_s omega^2, kv = 2 zeta m_s omega (m_s = 2M/3) they oscillate
    at Omega = omega sqrt(m_s / lambda) with damping ratio zeta sqrt(m_s / lambda)."""
    return tuple(
        (math.sqrt(r), damping_ratio * math.sqrt(r)) for r in (2.0 / 3.0, 2.0)
    )  # fmt: skip


def _amplification(integrator: str, a: float, zeta: float) -> np.ndarray:
    """One step's matrix on (q, h q') of q'' = -Omega^2 q - 2 zeta Omega q', a = Omega h:
    MuJoCo's semi-implicit Euler (damping explicit) or RK4."""
    A = np.array([[0.0, 1.0], [-a * a, -2.0 * zeta * a]])
    if integrator == "euler":
        return np.array([[1.0 - a * a, 1.0 - 2.0 * zeta * a], [-a * a, 1.0 - 2.0 * zeta * a]])
    step, term = np.eye(2), np.eye(2)
    for k in range(1, 5):
        term = term @ A / k
        step = step + term
    return step


def servo_stability_limit(integrator: str, damping_ratio: float = SERVO_DAMPING_RATIO) -> float:
    """Largest omega h at which both stroke modes (:func:`stroke_modes`) of the servo-held
    swimmer are stable under MuJoCo's `integrator` (spectral radius of the step <= 1; found by
    bisection). For zeta = 1 the fast mode, real at -(2 + sqrt 2) omega, sets it: 0.816 for RK4
    (RK4's real-axis limit 2.785 / 3.414), 0.45 for Euler."""
    limits = []
    for ratio, zeta in stroke_modes(damping_ratio):

        def stable(a: float, zeta: float = zeta) -> bool:
            return max(abs(np.linalg.eigvals(_amplification(integrator, a, zeta)))) <= 1 + 1e-12

        lo, hi = 0.0, 8.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        limits.append(lo / ratio)
    return min(limits)


def build_spec(
    *,
    rho: float = 1.0,
    R: float = 1.0,
    shell: float = 1.0,
    distance: float = REST_DISTANCE,
    omega: float = SERVO_OMEGA,
    damping_ratio: float = SERVO_DAMPING_RATIO,
    timestep: float = TIMESTEP,
    integrator: str = INTEGRATOR,
    variant: str = "paper",
) -> mujoco.MjSpec:
    """The swimmer's MjSpec: the spheres at rest distance `distance` (= the joints' ``ref``),
    servos of natural frequency `omega` (rad/s) and damping ratio `damping_ratio`.

    Raises ValueError naming the offending parameter."""
    _check(rho, R, shell, distance, omega, damping_ratio, timestep, integrator)
    spec = mujoco.MjSpec()
    spec.modelname = NAME
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATORS[integrator]
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.compiler.autolimits = True
    declare_fluid(spec, rho, variant)
    spec.visual.global_.offwidth = 960
    spec.visual.global_.offheight = 540
    spec.worldbody.add_light(pos=[0, 0, 20], dir=[0, 0, -1])
    spec.worldbody.add_camera(name="top", pos=[0, 0, 4.0 * (distance + R)], quat=[1, 0, 0, 0])

    middle = _sphere(spec.worldbody, 2, [0.0, 0.0, 0.0], rho, R, shell)
    middle.add_joint(name="x", type=_SLIDE, axis=[1, 0, 0], ref=0.0)
    for index, joint, sign in ((1, "d12", -1.0), (3, "d23", 1.0)):
        body = _sphere(middle, index, [sign * distance, 0.0, 0.0], rho, R, shell)
        body.add_joint(name=joint, type=_SLIDE, axis=[sign, 0, 0], ref=distance)
        m_s = stroke_inertia(rho, R, shell)
        act = spec.add_actuator(
            name=f"servo_{joint}",
            target=joint,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrlrange=list(SAFE_RANGE),
        )
        act.set_to_position(kp=m_s * omega**2, kv=2.0 * damping_ratio * m_s * omega)
    return spec


def _sphere(parent, index: int, pos, rho: float, R: float, shell: float) -> mujoco.MjsBody:
    """Fluid sphere body ``sphere{index}``: thin-shell inertia (2/3) m R^2, its ballast, its
    contact-free sphere geom ``shell{index}`` of size R."""
    body = parent.add_body(
        name=f"sphere{index}",
        pos=list(pos),
        mass=shell,
        ipos=[0.0, 0.0, 0.0],  # an unset ipos makes MjSpec.to_xml drop the <inertial>
        inertia=[2.0 / 3.0 * shell * R**2] * 3,
        explicitinertial=True,
    )
    tag_fluid_sphere(body)
    add_ballast(body, rho, R)
    body.add_geom(
        name=f"shell{index}",
        type=_SPHERE,
        size=[R, 0, 0],
        contype=0,
        conaffinity=0,
        condim=1,
        rgba=_COLOURS[index - 1],
    )
    return body


def _check(rho, R, shell, distance, omega, damping_ratio, timestep, integrator) -> None:
    for name, value in (
        ("rho", rho), ("R", R), ("shell", shell), ("omega", omega),
        ("damping_ratio", damping_ratio), ("timestep", timestep),
    ):  # fmt: skip
        if not value > 0:
            raise ValueError(f"{NAME}: {name} must be positive, got {value!r}")
    lo, hi = SAFE_RANGE
    if not (2.0 * R < lo and lo <= distance <= hi):
        raise ValueError(
            f"{NAME}: rest distance {distance!r} must lie in the safe range {SAFE_RANGE}, whose "
            f"lower end must exceed 2 R = {2.0 * R!r} (the spheres touch there)"
        )
    if integrator not in INTEGRATORS:
        raise ValueError(
            f"{NAME}: integrator {integrator!r}; expected one of {sorted(INTEGRATORS)}"
        )
    allowed = STABILITY_MARGIN * servo_stability_limit(integrator, damping_ratio)
    if omega * timestep > allowed:
        raise ValueError(
            f"{NAME}: omega * timestep = {omega:g} rad/s * {timestep:g} s = "
            f"{omega * timestep:.3g} makes the stroke servos unstable under {integrator}: it must "
            f"be at most {allowed:.3g} ({STABILITY_MARGIN:g} of the limit of the fastest stroke "
            f"mode); lower omega or the timestep"
        )


def build_model(**kwargs: object) -> mujoco.MjModel:
    """Compile :func:`build_spec` (keywords as there; the fluid plugin must be registered)."""
    return build_spec(**kwargs).compile()  # type: ignore[arg-type]


_HEADER = """
  Generated by scripts/generate_mjcf.py from mjcf/swimmer3.py; do not edit by hand.
  The collinear three-sphere swimmer (issue 10, 6(d)): radii R, shell masses m, density rho.
  sphere2 slides on x (its world x); sphere1 and sphere3 are its children on the stroke joints
  d12, d23, whose qpos is the centre distance (ref = rest distance). The position servos
  servo_d12, servo_d23 have physical gains kp = m_s omega^2, kv = 2 zeta m_s omega
  (omega = {omega!r} rad/s, zeta = {zeta!r}, m_s = (2/3)(m + (2/3) pi rho R^3)), their ctrlrange
  the safe stroke range. Contacts are off. Each *_added_mass body is ballast (the isolated added
  mass, subtracted by the plugin), as in the paper's models.
"""


def to_xml(**kwargs: object) -> str:
    """MJCF text of :func:`build_spec`, inertias and servo gains at full double precision
    (``MjSpec.to_xml`` rounds to six digits)."""
    spec = build_spec(**kwargs)  # type: ignore[arg-type]
    omega = float(kwargs.get("omega", SERVO_OMEGA))  # type: ignore[arg-type]
    zeta = float(kwargs.get("damping_ratio", SERVO_DAMPING_RATIO))  # type: ignore[arg-type]
    return exact_xml(spec, _HEADER.format(omega=omega, zeta=zeta))


def path() -> Path:
    """The shipped ``swimmer3.xml`` (``mjcf.path``, which finds every shipped model)."""
    from mjcf import path as shipped  # (the package imports its modules first)

    return shipped(NAME)


def load() -> mujoco.MjModel:
    """Compile the shipped ``swimmer3.xml``."""
    return mujoco.MjModel.from_xml_path(str(path()))


def write(directory: Path | str) -> Path:
    """Write the default swimmer as ``swimmer3.xml`` into `directory`; returns the path."""
    target = Path(directory) / f"{NAME}.xml"
    target.write_text(to_xml())
    return target


__all__ = [
    "INTEGRATOR",
    "NAME",
    "REST_DISTANCE",
    "SAFE_RANGE",
    "SERVO_DAMPING_RATIO",
    "SERVO_OMEGA",
    "TIMESTEP",
    "STABILITY_MARGIN",
    "build_model",
    "build_spec",
    "load",
    "path",
    "servo_stability_limit",
    "stroke_inertia",
    "stroke_modes",
    "to_xml",
    "write",
]
