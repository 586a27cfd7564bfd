"""What a fluid model holds that the fluid does not model, or models only with care: the
RuntimeWarnings given when a model's fluid is read (:func:`hydro_plugin.declaration.read`).

Each function takes the declaration's model view (:class:`hydro_plugin.declaration.ModelView`)
and the fluid's spheres (:class:`hydro_plugin.declaration.FluidSphere`) and warns, naming the
sphere, geom, sensor or option: a sphere without a ballast in a model with constraints, or too
light against the fluid; a colliding part of a sphere's rigid body outside the sphere; a force or
torque sensor above spheres; MuJoCo's own fluid model acting as well; a colliding plane that is
not a declared wall; any other colliding geom outside the fluid's spheres; a body shaped like a
ballast but not tagged as one.
"""

from __future__ import annotations

import ctypes
import math

import mujoco
import numpy as np

from hydro_plugin import sensor_subtrees, user_warning
from mjcf import schema


def _warn(text: str) -> None:
    """A RuntimeWarning, attributed to the user's line (:mod:`hydro_plugin.user_warning`)."""
    user_warning.warn(text)


#: A sphere that moves, without a ballast, on a rigid body (the sphere's body and what is welded
#: to it) of mass this many times below its isolated added mass gets a RuntimeWarning
#: (:func:`light_shells`).
LIGHT_SHELL_RATIO = 1e6


def warn_all(view, spheres: tuple, rho: float, walls: tuple) -> None:
    """Every warning of this module for the fluid of density `rho`, `spheres` and `walls`."""
    for s in spheres:
        outer_geoms(view, s.name, s.body, s.geom, s.R)
    light_shells(view, spheres, rho)
    force_sensors(view, spheres, rho, walls)
    mujoco_fluid(view)
    undeclared_planes(view, walls, spheres)
    unseen_geoms(view, spheres)
    flexes(view)
    untagged_ballasts(view, spheres, rho)


def untagged_ballasts(view, spheres: tuple, rho: float) -> None:
    """RuntimeWarning for each body welded to a sphere's body (a child without joints), not
    tagged with the fluid's instance, that is what a ballast is (:mod:`mjcf.schema`): no geoms,
    mass, gravcomp 1, no rotational inertia, at the sphere's centre (a weightless point mass
    elsewhere may be a mechanism's). MuJoCo counts its mass as the sphere's inertia and
    the plugin, which does not know it, adds the whole added mass besides: with the builder's
    ballast of mass A_0 the added mass is counted twice (a free sphere accelerated at
    1 / (m + 2 A_0))."""
    m = view.m
    parent = view.array("body_parentid", m.nbody)
    jntnum = view.array("body_jntnum", m.nbody)
    geomnum = view.array("body_geomnum", m.nbody)
    tagged = view.array("body_plugin", m.nbody)
    mass = view.array("body_mass", m.nbody, ctypes.c_double)
    gravcomp = view.array("body_gravcomp", m.nbody, ctypes.c_double)
    inertia = view.array("body_inertia", 3 * m.nbody, ctypes.c_double).reshape(-1, 3)
    geom_pos = view.array("geom_pos", 3 * m.ngeom, ctypes.c_double).reshape(-1, 3)
    for s in spheres:
        for b in range(m.nbody):
            if parent[b] != s.body or b == s.body or tagged[b] >= 0 or jntnum[b] or geomnum[b]:
                continue
            centre = view.mass_centre_in_parent(b)  # in the sphere body's frame
            at_centre = np.all(np.abs(centre - geom_pos[s.geom]) <= 1e-9 * s.R)
            if at_centre and mass[b] > 0 and gravcomp[b] == 1.0 and not np.any(inertia[b]):
                added = schema.isolated_added_mass(rho, s.R)
                _warn(
                    f"body '{view.name('body', b)}' on fluid sphere '{s.name}' is shaped like a "
                    f"ballast (a weightless point mass of {mass[b]:.6g}; the sphere's isolated "
                    f"added mass is {added:.6g}) but is not tagged with the fluid's instance: "
                    f"MuJoCo counts its mass as inertia and the fluid adds its whole added mass "
                    f"besides; tag it (<plugin instance=...>) if it is the ballast"
                )


def force_sensors(view, spheres: tuple, rho: float, walls: tuple) -> None:
    """RuntimeWarning for each force or torque sensor with fluid spheres below it
    (:mod:`hydro_plugin.sensor_subtrees`), unless nothing is missing from its reading: one
    sphere, no wall, its whole added mass in its ballast (the plugin adds no force), and no
    gravity (so no gravity compensation either)."""
    m = view.m
    if not m.nsensor:
        return
    gravity = m.opt.gravity
    weightless = bool(m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)) or not any(
        gravity[k] for k in range(3)
    )
    if len(spheres) == 1 and not walls and weightless:
        added = schema.isolated_added_mass(rho, spheres[0].R)
        if abs(spheres[0].ballast - added) <= 1e-12 * added:
            return
    below = sensor_subtrees.spheres_below(
        view.array("sensor_type", m.nsensor), view.array("sensor_objid", m.nsensor),
        view.array("site_bodyid", m.nsite), view.array("body_parentid", m.nbody),
        [s.body for s in spheres],
    )  # fmt: skip
    if below:
        listed = [(view.name("sensor", i), [spheres[k].name for k in found])
                  for i, found in below.items()]  # fmt: skip
        _warn(sensor_subtrees.warning_text(listed))


def light_shells(view, spheres: tuple, rho: float) -> None:
    """RuntimeWarning for each moving sphere without a ballast whose rigid body is light against
    the fluid. In exact arithmetic the motion does not depend on the ballast; in floating point,
    MuJoCo divides the fluid's force (which carries the fluid's inertia) by that body's mass, so
    rounding grows by the ratio of added mass to it, and a run drifts from the exact one."""
    m = view.m
    parent = view.array("body_parentid", m.nbody)
    jntnum = view.array("body_jntnum", m.nbody)
    mass = view.array("body_mass", m.nbody, ctypes.c_double)
    roots = []  # the body whose joints move each body (0: fixed to the world)
    for b in range(m.nbody):  # MuJoCo orders parents before their children
        roots.append(b if b == 0 or jntnum[b] > 0 else roots[int(parent[b])])
    constrained = constraints_possible(view)
    for sphere in spheres:
        root = roots[sphere.body]
        if root == 0 or sphere.ballast_bodies:
            continue
        carried = float(sum(mass[b] for b in range(m.nbody) if roots[b] == root))
        added = schema.isolated_added_mass(rho, sphere.R)
        if constrained:
            _warn(
                f"fluid sphere '{sphere.name}' has no ballast: MuJoCo sizes the softness of "
                f"contacts, limits, equalities and friction loss (solref, solimp) from inverse "
                f"weights it sets at compile time from the bodies' masses (dof_invweight0, "
                f"body_invweight0), here {carried:g} without the added mass {added:g}, so any "
                f"that acts on it is softer than on the sphere in the fluid; give it a ballast "
                f"(mjcf.builder.add_ballast), which MuJoCo weighs in"
            )
        if not carried * LIGHT_SHELL_RATIO < added:
            continue
        ratio = added / carried if carried > 0 else math.inf
        _warn(
            f"fluid sphere '{sphere.name}' has no ballast, and the rigid body that carries it has "
            f"mass {carried:g}, {ratio:.1e} times below its added mass {added:g}: MuJoCo divides "
            f"the fluid's force by that mass, which amplifies rounding by about that ratio; give "
            f"it a ballast (mjcf.builder.add_ballast; README, 'The fluid declaration in MJCF')"
        )


def constraints_possible(view) -> bool:
    """Whether the model can have constraint rows: a limited joint or tendon, an equality,
    friction loss, or contacts (an explicit contact pair, or two geoms with collision flags;
    contacts enabled), constraints enabled."""
    m = view.m
    disabled = m.opt.disableflags
    if disabled & int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT):
        return False
    contype = view.array("geom_contype", m.ngeom)
    conaffinity = view.array("geom_conaffinity", m.ngeom)
    flagged = np.count_nonzero((contype != 0) | (conaffinity != 0)) >= 2
    colliding = not disabled & int(mujoco.mjtDisableBit.mjDSBL_CONTACT) and (
        m.npair > 0 or flagged
    )
    return bool(
        colliding
        or m.neq > 0
        or np.any(view.array("jnt_limited", m.njnt, ctypes.c_uint8) != 0)  # mjtByte
        or np.any(view.array("tendon_limited", m.ntendon, ctypes.c_uint8) != 0)
        or np.any(view.array("dof_frictionloss", m.nv, ctypes.c_double) != 0)
        or np.any(view.array("tendon_frictionloss", m.ntendon, ctypes.c_double) != 0)
    )


def welded_bodies(view, body: int) -> list[int]:
    """The bodies of `body`'s rigid body: the first of it and its ancestors that has joints (or
    `body` itself, on a sphere fixed to the world, whose ancestors are the world's), and the
    descendants welded to that one."""
    m = view.m
    parent = view.array("body_parentid", m.nbody)
    jntnum = view.array("body_jntnum", m.nbody)
    root = body
    while jntnum[root] == 0 and parent[root] != 0:
        root = int(parent[root])
    if jntnum[root] == 0:  # fixed to the world: not the floor and the walls with it
        root = body
    welded = [root]
    for b in range(root + 1, m.nbody):  # MuJoCo orders parents before their children
        if jntnum[b] == 0 and int(parent[b]) in welded:
            welded.append(b)
    return welded


def outer_geoms(view, name: str, body: int, sphere: int, R: float) -> None:
    """RuntimeWarning for each geom of a fluid sphere's rigid body (its body and those welded to
    it), besides the sphere, that collides (contype or conaffinity set) and reaches outside the
    sphere (its bounding sphere, geom_rbound, about its centre at qpos0): the fluid is solved
    for the sphere alone, so the flow such a part would move (a fin, a rod) is not in the
    model. Geoms inside the shell, and visual geoms, are not in the fluid."""
    from hydro_plugin.manybody_degree import qpos0_centres

    m = view.m
    bodies = welded_bodies(view, body)
    geom_body = view.array("geom_bodyid", m.ngeom)
    rbound = view.array("geom_rbound", m.ngeom, ctypes.c_double)
    contype = view.array("geom_contype", m.ngeom)
    conaffinity = view.array("geom_conaffinity", m.ngeom)
    parts = [
        g for g in range(m.ngeom)
        if g != sphere and int(geom_body[g]) in bodies and (contype[g] or conaffinity[g])
    ]  # fmt: skip
    if not parts:
        return
    centres = qpos0_centres(view, [sphere, *parts])
    for g, centre in zip(parts, centres[1:], strict=True):
        reach = float(np.linalg.norm(centre - centres[0]) + rbound[g])
        if reach > R * (1.0 + 1e-9):
            label = view.name("geom", g) or f"#{g}"
            _warn(
                f"fluid sphere '{name}': geom '{label}' of its rigid body reaches outside the "
                f"sphere (to {reach:.6g} from the centre, R = {R:.6g}); the fluid is solved for "
                f"the sphere alone, so the flow around that geom is not modelled"
            )


def mujoco_fluid(view) -> None:
    """RuntimeWarning when MuJoCo's own fluid model is on (option density or viscosity above
    zero): it adds drag, and lift for geoms with fluidshape="ellipsoid", to every body with mass
    and inertia, the internal masses inside the shells included, which the ideal-fluid plugin
    neither holds nor corrects."""
    opt = view.m.opt
    if not (opt.density > 0 or opt.viscosity > 0):
        return
    _warn(
        f"option density = {opt.density:g}, viscosity = {opt.viscosity:g}: MuJoCo's own fluid "
        f"model acts as well, adding drag (and lift, for geoms with fluidshape=\"ellipsoid\") "
        f"to every body with mass and inertia, the internal masses inside the shells included; "
        f"the ideal-fluid plugin neither holds nor corrects those forces. Set density and "
        f"viscosity to 0 to leave the fluid to the plugin"
    )


def undeclared_planes(view, walls: tuple, spheres: tuple) -> None:
    """RuntimeWarning naming the plane geoms that are not declared walls but can touch a fluid
    sphere (contacts and constraints enabled, and their collision bits meet a sphere geom's on
    another rigid body with no exclude between them, or an explicit contact pair joins them): a
    floor or a tank side that the flow does not see (the spheres move beside it as in an
    unbounded fluid)."""
    m = view.m
    if _no_contacts(m):
        return
    types = view.array("geom_type", m.ngeom)
    geom_body = view.array("geom_bodyid", m.ngeom)
    weld = view.array("body_weldid", m.nbody)
    excluded = {int(e) for e in view.array("exclude_signature", m.nexclude)}
    contype = view.array("geom_contype", m.ngeom)
    conaffinity = view.array("geom_conaffinity", m.ngeom)
    pairs = zip(view.array("pair_geom1", m.npair), view.array("pair_geom2", m.npair), strict=True)
    paired = {frozenset((int(a), int(b))) for a, b in pairs}
    declared = {name for name, _ in walls}
    balls = [s.geom for s in spheres]

    def filtered(g: int, b: int) -> bool:  # MuJoCo never collides them: same weld, excluded
        bg, bb = int(geom_body[g]), int(geom_body[b])
        return weld[bg] == weld[bb] or ((min(bg, bb) << 16) + max(bg, bb)) in excluded

    def bits_meet(g: int, b: int) -> bool:
        return bool((contype[g] & conaffinity[b]) or (contype[b] & conaffinity[g]))

    def touches(g: int) -> bool:
        return any(
            frozenset((g, b)) in paired or (bits_meet(g, b) and not filtered(g, b))
            for b in balls
        )

    undeclared = [
        view.name("geom", g) for g in range(m.ngeom)
        if int(types[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE) and touches(g)
    ]  # fmt: skip
    undeclared = [name for name in undeclared if name not in declared]
    _warn_naming(
        undeclared,
        "plane geom(s) {} can touch fluid spheres but are not declared as walls: the fluid does "
        "not see them, so spheres near them move as in an unbounded fluid; to model one by "
        "images, name it and list it in the fluid's 'walls' config (a world-body plane; up to "
        "three, mutually perpendicular)",
    )


def _warn_naming(names: list[str], text: str) -> None:
    """_warn(text) with the quoted names listed at its '{}', if there are any."""
    if names:
        _warn(text.format(", ".join(f"'{name}'" for name in names)))


def _no_contacts(m) -> bool:
    """Whether contacts or constraints are disabled (no geom then touches a sphere)."""
    off = int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return bool(m.opt.disableflags & off)


def unseen_geoms(view, spheres: tuple) -> None:
    """RuntimeWarning naming the colliding geoms (contype or conaffinity set, contacts and
    constraints enabled) that the flow does not see and that are not warned about elsewhere:
    not a fluid sphere, not a plane (:func:`undeclared_planes`), not part of a fluid sphere's
    rigid body (:func:`outer_geoms`) and not inside a fluid sphere at qpos0 (an internal mass).
    A sphere whose body was not tagged with the fluid's instance is one; so is a fixed obstacle
    in the tank. The flow is solved for the tagged spheres alone, so each moves through it, or
    stands in it, as in empty space."""
    m = view.m
    if _no_contacts(m) or not spheres:
        return
    types = view.array("geom_type", m.ngeom)
    geom_body = view.array("geom_bodyid", m.ngeom)
    contype = view.array("geom_contype", m.ngeom)
    conaffinity = view.array("geom_conaffinity", m.ngeom)
    rbound = view.array("geom_rbound", m.ngeom, ctypes.c_double)
    ours = {s.geom for s in spheres}
    carried = {b for s in spheres for b in welded_bodies(view, s.body)}
    candidates = [
        g for g in range(m.ngeom)
        if (contype[g] or conaffinity[g]) and g not in ours
        and int(types[g]) != int(mujoco.mjtGeom.mjGEOM_PLANE) and int(geom_body[g]) not in carried
    ]  # fmt: skip
    if not candidates:
        return
    from hydro_plugin.manybody_degree import qpos0_centres

    centres = qpos0_centres(view, [s.geom for s in spheres] + candidates)
    balls, parts = centres[: len(spheres)], centres[len(spheres) :]
    radii = np.array([s.R for s in spheres])
    unseen = [
        view.name("geom", g) for g, centre in zip(candidates, parts, strict=True)
        if not np.any(np.linalg.norm(balls - centre, axis=1) + rbound[g] <= radii * (1 + 1e-9))
    ]  # fmt: skip
    _warn_naming(
        unseen,
        "geom(s) {} collide but are not in the fluid: the flow is solved for the tagged spheres "
        "(and declared walls) alone, so they move through it, or stand in it, as in empty "
        "space; a sphere geom enters the fluid when its body is tagged (<plugin instance=...>)",
    )


def flexes(view) -> None:
    """RuntimeWarning naming the model's flexes (deformable objects): the fluid is solved for the
    tagged spheres alone, so a flex moves through it as through empty space."""
    _warn_naming(
        [view.name("flex", f) for f in range(view.m.nflex)],
        "flex {}: the fluid is solved for the tagged spheres alone, so a deformable object moves "
        "through it as through empty space (no added mass, no coupling)",
    )
