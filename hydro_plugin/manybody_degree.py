"""The degree L of the many-body multipole solve (variant ``exact``, three or more spheres).

L is chosen once per model, at its reference configuration qpos0, as the smallest degree at
which the fluid inertia A changes by at most the declared ``tolerance`` x its largest entry
from L - 1 (:func:`hydro_plugin.kernel.manybody.degree_for_tolerance`; the convergence is
geometric, so the error of A at L is then below the tolerance with margin), and at most
:data:`MAX_DEGREE`.

Why fixed: at a fixed L the truncated multipole system has an energy T(P) = 1/2 V.A(P) V that
is a smooth function of the centres, and the kernel's forces g = -(dA/dt) V + dT/dP are its
exact derivatives, so a released run conserves that energy. A degree chosen per step would
make T jump whenever L changes.

What it means when spheres come closer than at qpos0: the tolerance is no longer guaranteed.
The error of A decays like lam^(2L), lam = max_i xi_i/R_i with xi_i the distance from centre i
of the pair's limit point (docs/exact.md), and lam grows to 1 at contact, where the squeeze
motions converge only like L^-2: no affordable L meets 1e-6 there. For 1e-6, three equal
spheres on a line need L = 9 at spacing 2.5 R, 11 at 2.3 R and 16 at 2.1 R (degree_for_tolerance;
the cost per step grows like L^4). Choosing L at contact distance is therefore not an option;
a model that must meet the tolerance at its
closest approach should be declared with qpos0 at that approach (or a tighter tolerance). When
the solve itself stops converging (spheres too deep into contact for L) the plugin fails with a
message saying so.
"""

from __future__ import annotations

import ctypes
import warnings

import mujoco
import numpy as np

#: The largest degree the many-body solve is given: its cost grows like N^2 L^4 per step
#: (scripts/bench_manybody.py: N = 8, L = 12 takes 34 ms per call on the 2-core VM), its
#: scratch like (N^2/2 + 6) L^4 words (N = 8, L = 20: about 50 MB).
MAX_DEGREE = 20
_CACHE: dict[tuple, tuple[int, bool]] = {}


def qpos0_centres(view, geoms: list[int]) -> np.ndarray:
    """World centres (len(geoms), 3) of sphere geoms at the model's reference configuration
    qpos0, from the body tree (``body_pos``, ``body_quat``, ``geom_pos``) of `view` (a
    :class:`hydro_plugin.declaration.ModelView`): what mj_kinematics gives at qpos = qpos0
    (slide and hinge joints at zero displacement, ball joints at the identity, free joints at
    their qpos0, the body's frame). No mjData: making one inside the plugin's init would init
    the plugin again."""
    m = view.m
    parent = view.array("body_parentid", m.nbody)
    pos = view.array("body_pos", 3 * m.nbody, ctypes.c_double).reshape(-1, 3)
    quat = view.array("body_quat", 4 * m.nbody, ctypes.c_double).reshape(-1, 4)
    gpos = view.array("geom_pos", 3 * m.ngeom, ctypes.c_double).reshape(-1, 3)
    gbody = view.array("geom_bodyid", m.ngeom)
    xpos, xquat = np.zeros((m.nbody, 3)), np.zeros((m.nbody, 4))
    xquat[0, 0] = 1.0
    for b in range(1, m.nbody):  # MuJoCo orders parents before their children
        p = int(parent[b])
        mujoco.mju_rotVecQuat(xpos[b], np.array(pos[b]), xquat[p])
        xpos[b] += xpos[p]
        mujoco.mju_mulQuat(xquat[b], xquat[p], np.array(quat[b]))
    centres = np.zeros((len(geoms), 3))
    for k, g in enumerate(geoms):
        b = int(gbody[g])
        mujoco.mju_rotVecQuat(centres[k], np.array(gpos[g]), xquat[b])
        centres[k] += xpos[b]
    return centres


def choose_degree(centres: np.ndarray, radii: np.ndarray, tolerance: float) -> tuple[int, bool]:
    """(L, capped): the degree for `tolerance` at `centres` (n, 3), or MAX_DEGREE with capped
    True when that does not reach it. Cached per (radii, centres, tolerance): MuJoCo makes an
    instance buffer for every mjData."""
    centres = np.ascontiguousarray(centres, dtype=float)
    radii = np.ascontiguousarray(radii, dtype=float)
    key = (radii.tobytes(), centres.tobytes(), float(tolerance))
    if key not in _CACHE:
        from hydro_plugin.kernel.manybody import degree_for_tolerance

        try:
            _CACHE[key] = (degree_for_tolerance(centres, radii, tolerance, MAX_DEGREE), False)
        except RuntimeError:
            _CACHE[key] = (MAX_DEGREE, True)
    return _CACHE[key]


def model_degree(view, spheres, tolerance: float, label: str) -> int:
    """L for the model of `view` and its fluid spheres (declaration.FluidSphere): chosen at
    qpos0 (:func:`qpos0_centres`, :func:`choose_degree`); RuntimeWarning when capped, ValueError
    naming the spheres when two overlap at qpos0."""
    centres = qpos0_centres(view, [s.geom for s in spheres])
    radii = np.array([s.R for s in spheres])
    for i in range(len(spheres)):
        for j in range(i + 1, len(spheres)):
            if not np.linalg.norm(centres[j] - centres[i]) > radii[i] + radii[j]:
                raise ValueError(
                    f"{label}: fluid spheres '{spheres[i].name}' and '{spheres[j].name}' "
                    f"overlap at qpos0, where variant 'exact' chooses its degree L"
                )
    L, capped = choose_degree(centres, radii, tolerance)
    if capped:
        warnings.warn(
            f"{label}: variant 'exact' needs a degree L above {L} for tolerance "
            f"{tolerance:g} at qpos0 (spheres close together); using L = {L}, so the "
            f"tolerance is not met there",
            RuntimeWarning,
            stacklevel=2,
        )
    return L
