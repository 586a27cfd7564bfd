"""Small mechanisms for the reference, built with ``mujoco.MjSpec`` and the fluid declaration.

Every fluid sphere is a body tagged with :func:`mjcf.fluid.tag_fluid_sphere` holding one sphere
geom (its size is R); body masses are shell masses (the declared ``bodymass`` convention).
"""

from __future__ import annotations

import math

import mujoco

import hydro_plugin  # noqa: F401  (registers the fluid plugin with MuJoCo)
from comparisons.mechanism.fluid import isolated_added_mass
from comparisons.mechanism.tree import Prescription
from mjcf import schema
from mjcf.fluid import declare_fluid, tag_fluid_sphere

_SLIDE, _HINGE = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE


class _Builder:
    """An MjSpec with a fluid of density `rho` and helpers for bodies and joints."""

    def __init__(self, rho: float, variant: str, gravity=(0.0, 0.0, 0.0)) -> None:
        self.spec = mujoco.MjSpec()
        self.spec.option.gravity = list(gravity)
        plugin = declare_fluid(self.spec, rho, variant)
        self.rho = rho
        self.legacy = plugin.config[schema.BODYMASS] == "shell+added"

    def body(
        self,
        parent,
        name: str,
        pos,
        mass: float,
        inertia: float,
        ipos=(0, 0, 0),
        iquat=(1, 0, 0, 0),
    ):
        return parent.add_body(
            name=name, pos=list(pos), mass=mass, ipos=list(ipos), iquat=list(iquat),
            inertia=[inertia] * 3, explicitinertial=True,
        )  # fmt: skip

    def sphere(self, parent, name: str, pos, R: float, shell: float, offset=(0, 0, 0)):
        """A fluid sphere body of radius `R` and shell mass `shell` (thin shell inertia
        (2/3) m R^2 about its centre), its geom `offset` from the body origin."""
        extra = isolated_added_mass(self.rho, R) if self.legacy else 0.0
        body = self.body(parent, name, pos, shell + extra, 2.0 / 3.0 * shell * R**2, ipos=offset)
        # no contact: the reference (comparisons.mechanism) has none
        body.add_geom(name=f"{name}_geom", type=_SPHERE, size=[R, 0, 0], pos=list(offset),
                      contype=0, conaffinity=0)  # fmt: skip
        tag_fluid_sphere(body)
        return body

    @staticmethod
    def joint(body, name: str, kind, axis, pos=(0, 0, 0), k: float = 0.0, ref: float = 0.0):
        """A joint whose spring (stiffness `k`) rests at its reference `ref`."""
        return body.add_joint(
            name=name, type=kind, axis=list(axis), pos=list(pos), stiffness=k, ref=ref,
            springref=ref,
        )  # fmt: skip

    def compile(self) -> mujoco.MjModel:
        return self.spec.compile()


def pendulum_and_sphere(
    rho: float = 1.0,
    R: tuple[float, float] = (1.0, 1.0),
    shell: tuple[float, float] = (1.0, 2.0),
    L: float = 3.0,
    k: float = 5.0,
    start: tuple[float, float] = (4.2, 3.4),
    arm_mass: float = 0.5,
    gravity=(0.0, 0.0, 0.0),
    k_y: float = 0.0,
    obstacle: tuple[float, float] | None = None,
    variant: str = "paper",
) -> mujoco.MjModel:
    """A spring-loaded hinge pendulum (hinge ``swing`` about z at the origin, stiffness `k`)
    whose bob is a fluid sphere ``bob`` at distance `L` along x, next to a fluid sphere
    ``ball`` on slides ``bx``, ``by`` (its coordinates; ``by`` with stiffness `k_y`) at `start`.

    The arm (mass `arm_mass`, centre of mass off the axis, rotated inertial frame) carries a
    welded body whose sphere geom lies off its origin: the general kinematics is exercised.
    `obstacle`: a fixed fluid sphere (no joint) at ``(x, y)``, radius ``R[1]``.
    """
    b = _Builder(rho, variant, gravity)
    arm = b.body(b.spec.worldbody, "arm", (0, 0, 0), arm_mass, 0.05, ipos=(L / 2, 0.1, 0),
                 iquat=(math.cos(0.3), 0.0, math.sin(0.3), 0.0))  # fmt: skip
    arm.inertia = [0.05, 0.08, 0.11]
    b.joint(arm, "swing", _HINGE, (0, 0, 1), k=k)
    holder = b.body(arm, "holder", (L - 0.4, 0, 0), 1e-3, 1e-4)  # welded, no joint
    b.sphere(holder, "bob", (0, 0, 0), R[0], shell[0], offset=(0.4, 0, 0))
    ball = b.sphere(b.spec.worldbody, "ball", (start[0], start[1], 0), R[1], shell[1])
    b.joint(ball, "bx", _SLIDE, (1, 0, 0), ref=start[0])
    b.joint(ball, "by", _SLIDE, (0, 1, 0), k=k_y, ref=start[1])
    if obstacle is not None:
        b.sphere(b.spec.worldbody, "rock", (obstacle[0], obstacle[1], 0), R[1], 1.0)
    return b.compile()


def hinge_bob(
    rho: float = 1.0, R: float = 1.0, shell: float = 1.5, L: float = 3.0, k: float = 4.0,
    far: float = 1.0e4, gravity=(0.0, 0.0, 0.0), gravcomp: float = 0.0,
) -> mujoco.MjModel:  # fmt: skip
    """One fluid sphere ``bob`` (shell inertia (2/3) m R^2) at distance `L` along x from a
    spring-loaded hinge ``swing`` about z through the world origin; a second, fixed sphere
    ``far`` lies `far` away along y. ``L = 0`` spins the sphere about its own centre.
    `gravcomp`: the bob's gravity compensation (MuJoCo counts it at compile time)."""
    b = _Builder(rho, "paper", gravity)
    bob = b.sphere(b.spec.worldbody, "bob", (L, 0, 0), R, shell)
    bob.gravcomp = gravcomp
    b.joint(bob, "swing", _HINGE, (0, 0, 1), pos=(-L, 0, 0), k=k)
    b.sphere(b.spec.worldbody, "far", (0, far, 0), R, 1.0)
    return b.compile()


def rotating_rod(
    omega: float = 0.8, R: float = 1.0, shell: float = 1.5, r0: float = 0.5
) -> tuple[mujoco.MjModel, dict[str, Prescription]]:
    """A rod turning at the prescribed rate `omega` (hinge ``turn`` about z, ``q = omega t``)
    with a fluid sphere ``bead`` on a radial slide ``r`` along it, ``r0`` from the axis at
    ``r = 0``; a far fixed sphere completes the fluid."""
    b = _Builder(1.0, "paper")
    rod = b.body(b.spec.worldbody, "rod", (0, 0, 0), 0.3, 0.1, ipos=(1.0, 0, 0))
    b.joint(rod, "turn", _HINGE, (0, 0, 1))
    bead = b.sphere(rod, "bead", (r0, 0, 0), R, shell)
    b.joint(bead, "r", _SLIDE, (1, 0, 0))
    b.sphere(b.spec.worldbody, "far", (0, 0, 1.0e4), R, 1.0)
    return b.compile(), {"turn": lambda t: (omega * t, omega, 0.0)}


def planar_floater(rho: float = 1.0) -> mujoco.MjModel:
    """A free planar body (slides ``x``, ``y``, hinge ``th``) carrying three fluid spheres: one
    welded off its origin, one on a spring hinge ``arm``, one on a spring slide ``reach``, and a
    non-fluid internal mass on a spring slide ``inner``. No external force acts."""
    b = _Builder(rho, "lamb")
    hub = b.body(b.spec.worldbody, "hub", (0.2, -0.1, 0), 0.7, 0.3, ipos=(0.1, 0.05, 0))
    for name, kind, axis in (("x", _SLIDE, (1, 0, 0)), ("y", _SLIDE, (0, 1, 0)),
                             ("th", _HINGE, (0, 0, 1))):  # fmt: skip
        b.joint(hub, name, kind, axis)
    b.sphere(hub, "core", (0.3, 0.2, 0), 1.0, 1.0, offset=(-0.2, 0.1, 0))
    inner = b.body(hub, "inner", (0, 0, 0), 0.4, 0.01)
    b.joint(inner, "inner", _SLIDE, (0.6, 0.8, 0), k=3.0)
    link = b.body(hub, "link", (0.5, 0, 0), 0.2, 0.02, ipos=(1.5, 0, 0))
    b.joint(link, "arm", _HINGE, (0, 0, 1), k=6.0)
    b.sphere(link, "tip", (3.2, 0.3, 0), 0.8, 0.5)
    slider = b.body(hub, "slider", (-0.4, 0.2, 0), 0.1, 0.01)
    b.joint(slider, "reach", _SLIDE, (-0.6, 0.8, 0), k=4.0)
    b.sphere(slider, "side", (-1.0, 2.4, 0), 0.9, 0.8)
    return b.compile()


def three_sphere_swimmer(
    reverse: bool = False, R: float = 1.0, rho: float = 1.0, shell: float = 1.0,
    mean: float = 3.0, amp: float = 0.5,
) -> tuple[mujoco.MjModel, dict[str, Prescription]]:  # fmt: skip
    """Three spheres on the x axis: the middle one ``s2`` on slide ``x``, its neighbours on
    slides relative to it with the prescribed stroke ``d12 = mean + amp cos t`` (joint ``d12``,
    ``q = d12 - mean``) and ``d23 = mean + amp sin t`` (``- amp sin t`` when `reverse`)."""
    b = _Builder(rho, "paper")
    s2 = b.sphere(b.spec.worldbody, "s2", (0, 0, 0), R, shell)
    b.joint(s2, "x", _SLIDE, (1, 0, 0))
    s1 = b.sphere(s2, "s1", (-mean, 0, 0), R, shell)
    b.joint(s1, "d12", _SLIDE, (-1, 0, 0))
    s3 = b.sphere(s2, "s3", (mean, 0, 0), R, shell)
    b.joint(s3, "d23", _SLIDE, (1, 0, 0))
    sign = -1.0 if reverse else 1.0

    def d12(t: float) -> tuple[float, float, float]:
        return amp * math.cos(t), -amp * math.sin(t), -amp * math.cos(t)

    def d23(t: float) -> tuple[float, float, float]:
        return sign * amp * math.sin(t), sign * amp * math.cos(t), -sign * amp * math.sin(t)

    return b.compile(), {"d12": d12, "d23": d23}
