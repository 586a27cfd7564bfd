"""The walls of a fluid, the image system of its spheres, and the degree L of its many-body solve.

Walls are plane geoms of the world body listed in the fluid's ``walls`` config; the fluid lies on
the side their normals (the geom's z axis) point to. Up to three walls combine when they are
mutually perpendicular (a floor, a side wall, a corner): the reflections in them commute and
generate a finite group, 2^k copies of each sphere, so the method of images is exact for every
variant. Parallel walls (a channel) reflect the images into an infinite series, and walls at
another angle generate a dihedral group that is not implemented: both are refused, naming the
walls.

With variant ``exact`` and walls, the fluid of n spheres is the flow of their 2^k n copies (each
sphere and its mirror images in the k perpendicular walls, :mod:`hydro_plugin.kernel.walls`).
Unless that is one sphere and one image (the two-sphere table), the copies are solved by the
many-body multipole kernel at a degree L fixed per model and chosen at qpos0 for the declared
tolerance, as :mod:`hydro_plugin.manybody_degree` chooses it for spheres without walls, but for
the image system: the sphere-image pairs are pairs like any other, and a sphere close to a wall
is a pair close to contact (centre distance 2 h).
"""

from __future__ import annotations

import ctypes
import math

import mujoco
import numpy as np

from hydro_plugin.manybody_degree import (
    choose_degree,
    qpos0_centres,
    refuse_overlap,
    warn_capped,
)

#: |n_i . n_j| below this: perpendicular walls; above 1 - this: parallel walls.
PERPENDICULAR = 1e-9


def read_walls(view, label: str, text: str | None) -> tuple:
    """The walls of the ``walls`` config `text` (geom names, space-separated) of the model of
    `view` (a :class:`hydro_plugin.declaration.ModelView`): ((geom name, (point (3), unit
    normal (3))), ...), or () without the config. ValueError naming the geom for a name not in
    the model, not a plane, not of the world body, listed twice; naming both walls for two that
    are parallel or not perpendicular."""
    if text is None:
        return ()
    names = text.split()
    m = view.m
    geoms = {view.name("geom", g): g for g in range(m.ngeom)}
    types = view.array("geom_type", m.ngeom)
    bodies = view.array("geom_bodyid", m.ngeom)
    points = view.array("geom_pos", 3 * m.ngeom, ctypes.c_double).reshape(-1, 3)
    quats = view.array("geom_quat", 4 * m.ngeom, ctypes.c_double).reshape(-1, 4)
    walls = []
    for k, name in enumerate(names):
        if name not in geoms:
            raise ValueError(f"{label}: wall geom '{name}' (config 'walls') is not in the model")
        if name in names[:k]:
            raise ValueError(f"{label}: config 'walls' lists wall geom '{name}' twice")
        g = geoms[name]
        if int(types[g]) != int(mujoco.mjtGeom.mjGEOM_PLANE):
            raise ValueError(f"{label}: wall geom '{name}' must be a plane")
        if int(bodies[g]) != 0:
            raise ValueError(f"{label}: wall geom '{name}' must belong to the world body")
        normal = np.zeros(3)
        mujoco.mju_rotVecQuat(normal, np.array([0.0, 0.0, 1.0]), np.array(quats[g]))
        walls.append(
            (name, tuple(float(x) for x in points[g]) + tuple(normal / np.linalg.norm(normal)))
        )
    for i in range(len(walls)):
        for j in range(i + 1, len(walls)):
            (a, wa), (b, wb) = walls[i], walls[j]
            cosine = abs(float(np.dot(wa[3:], wb[3:])))
            if cosine > 1.0 - PERPENDICULAR:
                raise ValueError(
                    f"{label}: walls '{a}' and '{b}' (config 'walls') are parallel: a sphere "
                    f"between parallel walls has an infinite series of images, which is not "
                    f"implemented; declare one of them"
                )
            if cosine > PERPENDICULAR:
                angle = math.degrees(math.acos(cosine))
                raise ValueError(
                    f"{label}: walls '{a}' and '{b}' (config 'walls') meet at {angle:.6g} "
                    f"degrees; walls combine only when perpendicular (their images are then "
                    f"2^k copies of each sphere)"
                )
    return tuple(walls)


def images(centres: np.ndarray, radii: np.ndarray, wall: np.ndarray) -> tuple:
    """(centres2 (2^k n, 3), radii2 (2^k n,)) of the image system, in the kernel's order
    (copy c of sphere s at c n + s, reflected in the walls whose bit is set in c); `wall` is
    (point, unit normal) per wall, 6 k numbers (the walls perpendicular). The kernel's own
    reflection (:func:`hydro_plugin.kernel.walls.mirror`), so the degree is chosen for the
    system the plugin solves."""
    from hydro_plugin.kernel.walls import mirror

    P = np.ascontiguousarray(centres, dtype=float).ravel()
    radii = np.ascontiguousarray(radii, dtype=float)
    wall = np.ascontiguousarray(wall, dtype=float).ravel()
    total = image_count(len(radii), len(wall) // 6)
    radii2, P2, V2 = np.empty(total), np.empty(3 * total), np.empty(3 * total)
    mirror(radii, P, np.zeros_like(P), wall, radii2, P2, V2)
    return P2.reshape(-1, 3), radii2


def folding(n: int, wall: np.ndarray) -> np.ndarray:
    """F (3 2^k n x 3 n) with F^T A2 F the spheres' own A for the image system's A2: the
    copies' velocities for unit velocities of the spheres (the kernel's mirror), over
    sqrt(2^k) (the fluid's energy is 1/2^k of the copies')."""
    from hydro_plugin.kernel.walls import mirror

    wall = np.ascontiguousarray(wall, dtype=float).ravel()
    total = image_count(n, len(wall) // 6)
    F = np.empty((3 * total, 3 * n))
    radii2, P2, V2 = np.empty(total), np.empty(3 * total), np.empty(3 * total)
    for k in range(3 * n):
        V = np.zeros(3 * n)
        V[k] = 1.0
        mirror(np.ones(n), np.zeros(3 * n), V, wall, radii2, P2, V2)
        F[:, k] = V2
    return F / np.sqrt(total // n)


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
                    f"height {(centre - point) @ normal:.6g} <= R = {s.R:.6g}); 'exact' "
                    f"chooses its degree there: place it above (it may reach the wall later)"
                )
    refuse_overlap(spheres, centres, label)
    wall = np.concatenate([np.asarray(plane, dtype=float) for _, plane in walls])
    L, capped = choose_degree(*images(centres, radii, wall), tolerance, folding(len(radii), wall))
    if capped:
        warn_capped(label, L, tolerance, "spheres close to each other or to a wall")
    return L
