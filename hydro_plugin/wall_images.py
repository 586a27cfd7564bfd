"""The image system of fluid spheres beside plane walls, and the degree L of its many-body solve.

With variant ``exact`` and walls, the fluid of n spheres is the flow of their 2^k n copies (each
sphere and its mirror images in the k perpendicular walls, :mod:`hydro_plugin.kernel.walls`).
Unless that is one sphere and one image (the two-sphere table), the copies are solved by the
many-body multipole kernel at a degree L fixed per model and chosen at qpos0 for the declared
tolerance, as :mod:`hydro_plugin.manybody_degree` chooses it for spheres without walls, but for
the image system: the sphere-image pairs are pairs like any other, and a sphere close to a wall
is a pair close to contact (centre distance 2 h).
"""

from __future__ import annotations

import warnings

import numpy as np

from hydro_plugin.manybody_degree import choose_degree, qpos0_centres


def images(centres: np.ndarray, radii: np.ndarray, wall: np.ndarray) -> tuple:
    """(centres2 (2^k n, 3), radii2 (2^k n,)) of the image system, in the kernel's order
    (copy c of sphere s at c n + s, reflected in the walls whose bit is set in c); `wall` is
    (point, unit normal) per wall, 6 k numbers (the walls perpendicular)."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    walls = np.asarray(wall, dtype=float).reshape(-1, 6)
    copies = []
    for c in range(1 << len(walls)):
        x = centres.copy()
        for b, w in enumerate(walls):
            if (c >> b) & 1:
                x -= 2.0 * np.outer((x - w[:3]) @ w[3:], w[3:])
        copies.append(x)
    return np.vstack(copies), np.tile(np.asarray(radii, dtype=float), len(copies))


def image_count(n: int, walls: int) -> int:
    """Spheres of the image system: n spheres and their images in `walls` perpendicular walls."""
    return n << walls


def model_degree(view, spheres, walls, tolerance: float, label: str) -> int:
    """L for the image system of the fluid spheres (declaration.FluidSphere) of the model of
    `view` beside `walls` (((geom name, (point, normal)), ...)), at qpos0; RuntimeWarning when
    capped at manybody_degree.MAX_DEGREE; ValueError naming the sphere and the wall when a
    sphere reaches a wall at qpos0, or the spheres when two overlap."""
    centres = qpos0_centres(view, [s.geom for s in spheres])
    radii = np.array([s.R for s in spheres])
    for name, plane in walls:
        point, normal = np.array(plane[:3]), np.array(plane[3:])
        for s, centre in zip(spheres, centres, strict=True):
            if not (centre - point) @ normal > s.R:
                raise ValueError(
                    f"{label}: fluid sphere '{s.name}' reaches wall '{name}' at qpos0 (centre "
                    f"height {(centre - point) @ normal:.6g} <= R = {s.R:.6g}), where variant "
                    f"'exact' chooses its degree L"
                )
    for i in range(len(spheres)):
        for j in range(i + 1, len(spheres)):
            if not np.linalg.norm(centres[j] - centres[i]) > radii[i] + radii[j]:
                raise ValueError(
                    f"{label}: fluid spheres '{spheres[i].name}' and '{spheres[j].name}' "
                    f"overlap at qpos0, where variant 'exact' chooses its degree L"
                )
    wall = np.concatenate([np.asarray(plane, dtype=float) for _, plane in walls])
    L, capped = choose_degree(*images(centres, radii, wall), tolerance)
    if capped:
        warnings.warn(
            f"{label}: variant 'exact' needs a degree L above {L} for tolerance "
            f"{tolerance:g} at qpos0 (spheres close to each other or to a wall); using L = "
            f"{L}, so the tolerance is not met there",
            RuntimeWarning,
            stacklevel=2,
        )
    return L
