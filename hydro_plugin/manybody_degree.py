"""The degree L of the many-body multipole solve (variant ``exact``, three or more spheres).

L is chosen once per model, at its reference configuration qpos0, as the smallest degree at
which the fluid inertia A changes by at most the declared ``tolerance`` x its largest entry
from L - 1 and the geometric tail of those changes is below it too
(:func:`hydro_plugin.kernel.near_field.degree_for_tolerance`; measured against converged
references in tests/test_close_pairs.py), and at most :data:`MAX_DEGREE`.

Why fixed: at a fixed L the truncated multipole system has an energy T(P) = 1/2 V.A(P) V that
is a smooth function of the centres, and the kernel's forces g = -(dA/dt) V + dT/dP are its
exact derivatives, so a released run conserves that energy. A degree chosen per step would
make T jump whenever L changes.

What it means when spheres come closer than at qpos0: the tolerance is no longer guaranteed.
The solve carries each pair's converged two-sphere coefficients, down to contact
(:mod:`hydro_plugin.kernel.near_field`), so what L still truncates is the many-body remainder:
a close pair's response to the other spheres' non-uniform flow. Its error grows as a pair
closes, though far more slowly than the plain solve's, which decays like lam^(2L), lam =
max_i xi_i/R_i with xi_i the distance from centre i of the pair's limit point (docs/exact.md;
lam grows to 1 at contact, where the squeeze motion converges only like L^-2). No affordable L
meets 1e-6 for three or more spheres at contact (docs/exact.md gives the measured errors). A
model that must meet the tolerance at its closest approach should be declared with qpos0 at
that approach (or a tighter tolerance). When the solve itself stops converging (spheres too
deep into each other for L) the plugin fails with a message saying so.

Not silently: the plugin warns, once per mjData, through MuJoCo's warning path (mju_warning:
"WARNING: fluid plugin: ..."; the run goes on), when the plain solve's error bound
tol x (lam/lam0)^(2L) passes 10 x the tolerance, i.e. when a pair of the many-body system
(spheres, or a sphere and an image in the walls) has lam > lam0 x 10^(1/(2L))
(:func:`warning_rate`), lam0 the largest rate at qpos0 (:func:`reference_rate`, stored in the
instance buffer at init). It is a bound: with the near field the error is usually well below it
(tests/test_exact_proximity.py prints the error where it fires). The message names the pair (or
the sphere and the wall), L, the tolerance and the remedy (:func:`proximity_rows`). The check
is compiled (engine/terms.py, ``_warn_if_closer``); ``hydro_plugin.state`` warns the same way
(:func:`proximity_warning`).
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np

from hydro_plugin import user_warning

#: The largest degree the many-body solve is given: its cost grows like N^2 L^4 per step
#: (scripts/bench_manybody.py: N = 8, L = 12 takes 34 ms per call on the 2-core VM), its
#: scratch like (N^2/2 + 6) L^4 words (N = 8, L = 20: about 50 MB).
MAX_DEGREE = 20
_CACHE: dict[str, tuple[int, bool]] = {}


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


def choose_degree(
    centres: np.ndarray, radii: np.ndarray, tolerance: float, fold: np.ndarray | None = None
) -> tuple[int, bool]:
    """(L, capped): the degree for `tolerance` at `centres` (n, 3), or MAX_DEGREE with capped
    True when that does not reach it; `fold` as in degree_for_tolerance (an image system's
    spheres). Kept per (radii, centres, tolerance, fold) in this process (MuJoCo makes an
    instance buffer for every mjData) and in the table cache on disk (its dense solves are most
    of a later load's time)."""
    from hydro_plugin.exact import disk_cache

    centres = np.ascontiguousarray(centres, dtype=float)
    radii = np.ascontiguousarray(radii, dtype=float)
    fold = None if fold is None else np.ascontiguousarray(fold, dtype=float)
    args = (radii.tolist(), centres.tolist(), float(tolerance),
            None if fold is None else fold.tolist(), MAX_DEGREE)  # fmt: skip
    key = repr(args)
    if key not in _CACHE:

        def search() -> tuple[np.ndarray]:
            from hydro_plugin.kernel.near_field import degree_for_tolerance

            try:
                return (np.array([degree_for_tolerance(centres, radii, tolerance, MAX_DEGREE,
                                                       fold), 0.0]),)  # fmt: skip
            except RuntimeError:
                return (np.array([MAX_DEGREE, 1.0]),)

        (found,) = disk_cache.load_or_build("degree", args, search)
        _CACHE[key] = (int(found[0]), bool(found[1]))
    return _CACHE[key]


def refuse_overlap(spheres, centres: np.ndarray, label: str) -> None:
    """ValueError naming the first two fluid spheres (declaration.FluidSphere) that touch or
    overlap at `centres` (qpos0), where variant 'exact' chooses its degree L: the series
    converges there only algebraically, so no degree meets a tolerance."""
    for i in range(len(spheres)):
        for j in range(i + 1, len(spheres)):
            distance = np.linalg.norm(centres[j] - centres[i])
            contact = spheres[i].R + spheres[j].R
            if not distance > contact:
                raise ValueError(
                    f"{label}: fluid spheres '{spheres[i].name}' and '{spheres[j].name}' "
                    f"touch or overlap at qpos0 (centre distance {distance:.6g} <= "
                    f"R_i + R_j = {contact:.6g}), where variant 'exact' chooses its degree L "
                    f"for the tolerance, which needs them apart; place them apart at qpos0 "
                    f"(the solve then runs down to contact)"
                )


def model_degree(view, spheres, tolerance: float, label: str) -> int:
    """L for the model of `view` and its fluid spheres (declaration.FluidSphere): chosen at
    qpos0 (:func:`qpos0_centres`, :func:`choose_degree`); RuntimeWarning when capped, ValueError
    naming the spheres when two overlap at qpos0."""
    centres = qpos0_centres(view, [s.geom for s in spheres])
    radii = np.array([s.R for s in spheres])
    refuse_overlap(spheres, centres, label)
    L, capped = choose_degree(centres, radii, tolerance)
    if capped:
        warn_capped(label, L, tolerance, "spheres close together")
    return L


def warn_capped(label: str, L: int, tolerance: float, why: str) -> None:
    """The load-time warning when the degree search reaches MAX_DEGREE without showing the
    tolerance met: "may", since the search is conservative where the changes with L oscillate
    (a triangle 0.05 R apart is within 1e-6 at L = 20, tests/test_close_pairs.py)."""
    user_warning.warn(
        f"{label}: variant 'exact' could not show tolerance {tolerance:g} met at qpos0 by the "
        f"largest degree, L = {L} ({why}); using L = {L}, where the tolerance may not be met"
    )


#: The proximity warning's threshold on the bound of A's error, in units of the tolerance.
PROXIMITY_FACTOR = 10.0


def slowest_pair(centres: np.ndarray, radii: np.ndarray) -> tuple[float, int, int]:
    """(lam, p, q): the largest convergence rate over the pairs of spheres at `centres` (n, 3),
    and that pair; the plugin's compiled check runs the same function
    (:func:`hydro_plugin.kernel.exact.slowest_pair`)."""
    from hydro_plugin.kernel.exact import slowest_pair as kernel_slowest_pair

    radii = np.ascontiguousarray(radii, dtype=float)
    P = np.ascontiguousarray(centres, dtype=float).ravel()
    lam, p, q = kernel_slowest_pair(radii, P, len(radii))
    return float(lam), int(p), int(q)


def warning_rate(lam0: float, L: int) -> float:
    """The rate above which the error of A, which grows like lam^(2L) from the tolerance met at
    the rate lam0 of qpos0, exceeds PROXIMITY_FACTOR x that tolerance: lam0 x 10^(1/(2L))."""
    return lam0 * PROXIMITY_FACTOR ** (1.0 / (2 * L))


def _system(fluid, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centres, radii) of the spheres the many-body kernel solves: the fluid's spheres, or with
    walls their 2^k copies (wall_images.images, the kernel's order)."""
    radii = fluid.radii
    if not fluid.walls:
        return np.asarray(centres, dtype=float).reshape(-1, 3), radii
    from hydro_plugin.wall_images import images

    return images(centres, radii, fluid.wall)


def reference_rate(view, fluid) -> float:
    """lam0: the largest convergence rate at qpos0 of the many-body system of `fluid` (a
    declaration.FluidModel) in the model of `view`, pairs of a sphere and an image included."""
    return slowest_pair(*_system(fluid, qpos0_centres(view, list(fluid.geoms))))[0]


def proximity_rows(fluid) -> list[str]:
    """The proximity warning of each pair of the many-body system, then the failure of its
    solve with each pair closest, both in the order the plugin's compiled code indexes them
    (:func:`proximity_row`; the failures one block further): for each set c of walls (bit b:
    wall b; c = 0 without walls), each pair i < j of spheres, sphere i and the image of j in the
    walls of c; then for each c > 0, each sphere and its image in those walls."""
    names = [s.name for s in fluid.spheres]
    walls = [name for name, _ in fluid.walls]
    n = len(names)

    def in_walls(c: int) -> str:
        named = [f"'{walls[b]}'" for b in range(len(walls)) if (c >> b) & 1]
        return f"wall {named[0]}" if len(named) == 1 else "walls " + " and ".join(named)

    pairs = []  # (who, whether it is a sphere and a wall)
    for c in range(1 << len(walls)):
        for i in range(n):
            for j in range(i + 1, n):
                who = f"fluid spheres '{names[i]}' and '{names[j]}'"
                if c:
                    who = f"fluid sphere '{names[i]}' and the image of '{names[j]}' in "
                    who += in_walls(c)
                pairs.append((who, False))
    for c in range(1, 1 << len(walls)):
        pairs += [(f"fluid sphere '{s}' and {in_walls(c)}", True) for s in names]
    return [_proximity_message(fluid, who) for who, _ in pairs] + [
        _not_converged_message(fluid, who, wall) for who, wall in pairs
    ]


def _proximity_message(fluid, who: str) -> str:
    """One line (a message row of the instance buffer, engine/messages.py)."""
    return (
        f"{who} are closer than at qpos0, where L = {fluid.degree} met tolerance "
        f"{fluid.tolerance:g}: A's error may now exceed {PROXIMITY_FACTOR:g} x it; declare "
        f"qpos0 at the closest approach"
    )


def _not_converged_message(fluid, who: str, wall: bool = False) -> str:
    """As short (the failure of the solve with that pair closest); for a sphere and a wall, the
    likelier cause first: the sphere is passing into the wall (its plane has no contact with
    it), which ends the solve before the into-wall refusal at 1/8 of the radius."""
    cause = "it is passing into it (no contact with it?), or " if wall else ""
    return (
        f"the many-body solve (L = {fluid.degree}, from qpos0) did not converge with {who} this "
        f"close; {cause}declare qpos0 closer, or a lower tolerance"
    )


def proximity_row(n: int, walls: int, p: int, q: int) -> int:
    """Index in :func:`proximity_rows` of the pair p < q of the many-body system of n spheres in
    `walls` walls (copy c of sphere s at c n + s): the copies' walls differ by c = c_p ^ c_q
    (reflections are isometries, so the pair is sphere s_p and the image of s_q in c)."""
    c, s, t = (p // n) ^ (q // n), p % n, q % n
    npair = n * (n - 1) // 2
    if s == t:
        return (npair << walls) + (c - 1) * n + s
    i, j = min(s, t), max(s, t)
    return c * npair + i * (n - 1) - i * (i - 1) // 2 + j - i - 1


def proximity_warning(view, fluid, centres: np.ndarray) -> str | None:
    """The warning for the spheres of `fluid` at `centres` (n, 3), or None: the message of the
    pair with the largest rate lam when lam exceeds :func:`warning_rate` of the rate lam0 at
    qpos0 (:func:`reference_rate`) and the fluid's degree (the many-body solve only)."""
    if not fluid.manybody:
        return None
    lam, p, q = slowest_pair(*_system(fluid, centres))
    if not lam > warning_rate(reference_rate(view, fluid), fluid.degree):
        return None
    return proximity_rows(fluid)[proximity_row(len(fluid.spheres), len(fluid.walls), p, q)]
