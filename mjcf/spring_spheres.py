"""Unit fluid spheres on slide joints with springs: the ``exact`` many-body family (issue 11).

Spheres of radius 1 and shell mass 2 (no ballast: the shell alone keeps MuJoCo's mass matrix
well conditioned) at given centres, each on one slide joint per axis in `axes` with a spring of
`stiffness` (zero: free sliders), or welded to the world (`fixed`: still in the fluid), no
contacts and no gravity. ``scripts/bench_exact_step.py`` (cost per step) and
``tests/test_exact_manybody_plugin.py`` (physics) use it.
"""

from __future__ import annotations

from collections.abc import Sequence

_AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


def spring_spheres_xml(
    centres: Sequence[Sequence[float]],
    variant: str,
    tolerance: float,
    *,
    rho: float = 1.0,
    axes: str = "xyz",
    stiffness: float = 0.0,
    fixed: tuple[int, ...] = (),
    integrator: str = "Euler",
    timestep: float = 1e-3,
) -> str:
    """The MJCF text of the module docstring; `centres` are 2-D (z = 0) or 3-D points."""
    bodies = []
    for k, c in enumerate(centres):
        x, y, z = (*c, 0.0) if len(c) == 2 else c
        joints = "" if k in fixed else "".join(
            f'<joint name="{a}{k}" type="slide" axis="{_AXES[a]}" stiffness="{stiffness}"/>'
            for a in axes
        )  # fmt: skip
        bodies.append(
            f'<body name="s{k}" pos="{x} {y} {z}"><plugin instance="fluid"/>{joints}'
            f'<geom type="sphere" size="1" mass="2" contype="0" conaffinity="0"/></body>'
        )
    return f"""<mujoco>
  <option timestep="{timestep}" integrator="{integrator}" gravity="0 0 0"/>
  <extension><plugin plugin="coupled_spheres.fluid"><instance name="fluid">
    <config key="density" value="{rho}"/><config key="variant" value="{variant}"/>
    <config key="tolerance" value="{tolerance}"/>
  </instance></plugin></extension>
  <worldbody>{"".join(bodies)}</worldbody>
</mujoco>"""
