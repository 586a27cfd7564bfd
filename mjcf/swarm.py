"""A swarm of N fluid spheres in 3-D, each on a free joint with a driven internal mass: the
benchmark family of issue 12 (scripts/bench_scale.py) and a many-dof test model.

Spheres (R = 1, shell mass 1, with ballast) sit on a cubic lattice of spacing 3.5; each holds an
internal mass (mu = 1) on a slide joint along x, driven by a position servo (omega 200 rad/s,
critically damped against the reduced inertia of mass and sphere). No gravity, timestep 1e-3.
"""

from __future__ import annotations

import math

import mujoco

from mjcf import builder, fluid, schema

SPACING = 3.5
OMEGA = 200.0


def swarm_spec(
    n: int, rho: float = 1.0, R: float = 1.0, m: float = 1.0, mu: float = 1.0,
    variant: str = schema.DEFAULT_VARIANT,
) -> mujoco.MjSpec:
    """N free spheres with driven internal masses (see the module docstring), the fluid's
    coefficients of `variant`."""
    spec = mujoco.MjSpec()
    spec.modelname = f"swarm{n}"
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = 1e-3
    spec.compiler.autolimits = True
    fluid.declare_fluid(spec, rho, variant)
    side = math.ceil(n ** (1 / 3))
    reduced = mu * (m + builder.added_mass(rho, R)) / (mu + m + builder.added_mass(rho, R))
    for k in range(n):
        i, j, layer = k % side, (k // side) % side, k // side**2
        body = spec.worldbody.add_body(
            name=f"sphere{k}", pos=[SPACING * i, SPACING * j, SPACING * layer], mass=m,
            ipos=[0, 0, 0], inertia=[0.4 * m * R**2] * 3, explicitinertial=True,
        )  # fmt: skip
        body.add_freejoint(name=f"free{k}")
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R, 0, 0], condim=1)
        fluid.tag_fluid_sphere(body)
        builder.add_ballast(body, rho, R)
        inner = body.add_body(
            name=f"mass{k}", mass=mu, ipos=[0, 0, 0], inertia=[0.01] * 3, explicitinertial=True
        )
        inner.add_joint(
            name=f"xi{k}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], range=[-0.8, 0.8]
        )
        act = spec.add_actuator(
            name=f"servo{k}", target=f"xi{k}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.set_to_position(kp=reduced * OMEGA**2, kv=2 * reduced * OMEGA)
    return spec
