"""What the plugin checks again at every evaluation of what init read from the model, and the
diagnosis of an inertia that is not positive definite.

An edit of the model between steps (what ``mujoco.rollout`` and ``mujoco.batch`` do over models
that differ) reaches the plugin only through these reads: the ballasts' masses (read, and
refused by name when one gains weight or, on a sphere that can turn, leaves its centre), the
free spheres whose constant centre Jacobian rests on their centres at their bodies' origins,
the walls' plane geoms (refused by name when one moved: the image system is made at init), the
spheres' geom types (refused by name when one is no longer a sphere), the radii under variant
``exact`` (its tables and degree are made for the radii at init), the fluid
declaration itself (:func:`declaration_changed`), and the joint to name when M + A_q is not
positive definite.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit

from hydro_plugin.engine import access as x
from hydro_plugin.engine import capi
from hydro_plugin.engine import instance as I
from hydro_plugin.kernel import EXACT
from hydro_plugin.kernel.jit import inline


@njit(**x.JIT)
def ballast(ma, da, buf, h, radii):
    """Section "ballast", the ballast MuJoCo carries per sphere: its ballast bodies' body_mass as
    the model has it now (an edit of it between steps moves inertia between MuJoCo and the
    plugin, and leaves the total, and so the motion, as it was). Returns -1, or the message row
    of a ballast body that is no longer what init checked (hydro_plugin.declaration): with mass,
    weightless (gravcomp 1), a point mass (body_inertia 0: the fluid adds no rotational inertia,
    and domain randomization that scales every body's inertia would give it some) and, on a
    sphere that can turn, at its centre (``xipos`` against ``geom_xpos``; on a sphere that only
    translates, where on it the ballast sits does not change the motion). Section
    "ballast_bodies": their count, their first message row (three per ballast), then (body,
    sphere, whether the sphere can turn) for each."""
    ballast = x.section(buf, h, x.S_BALLAST, h[I.H_N])
    start = h[x.S_BALLAST_BODIES]
    entries = carray(capi.voidptr(buf + 8 * start), h[x.S_BALLAST_BODIES + 1] - start, np.int64)
    geoms = carray(capi.voidptr(buf + 8 * h[x.S_GEOMS]), h[I.H_N], np.int64)
    mass, gravcomp = x.i64(ma + h[x.M_BODY_MASS]), x.i64(ma + h[x.M_BODY_GRAVCOMP])
    inertia = x.i64(ma + h[x.M_BODY_INERTIA])
    xipos, geom_xpos = x.i64(da + h[x.D_XIPOS]), x.i64(da + h[x.D_GEOM_XPOS])
    ballast[:] = 0.0
    for k in range(entries[0]):
        body, s = entries[2 + 3 * k], entries[3 + 3 * k]
        if entries[4 + 3 * k] != 0:  # (a sphere that can turn)
            off, size = 0.0, 0.0
            for c in range(3):
                centre = x.f64(geom_xpos + 24 * geoms[s] + 8 * c)
                off += (x.f64(xipos + 24 * body + 8 * c) - centre) ** 2
                size += centre * centre
            # init's bound (1e-9 R on each body axis) as a length, and rounding
            if not np.sqrt(off) <= 2e-9 * radii[s] + 1e-14 * np.sqrt(size):
                return entries[1] + 3 * k
        body_mass = x.f64(mass + 8 * body)
        if body_mass != 0.0 and x.f64(gravcomp + 8 * body) != 1.0:
            return entries[1] + 3 * k + 1
        for c in range(3):
            if x.f64(inertia + 24 * body + 8 * c) != 0.0:
                return entries[1] + 3 * k + 2
        ballast[s] += body_mass
    return -1


@njit(**x.JIT)
def free_centre_moved(d, buf, h):
    """Whether a sphere whose centre Jacobian is constant because its centre is its free body's
    origin (hydro_plugin.support.constant_centre_jacobian, decided at init) has left that origin
    (``geom_xpos`` against ``xpos``), after an edit of geom_pos or geom_sameframe. Section
    "free_centres": their count, then (sphere, body) pairs."""
    da = capi.address_of(d)
    start = h[x.S_FREE_CENTRES]
    entries = carray(capi.voidptr(buf + 8 * start), h[x.S_FREE_CENTRES + 1] - start, np.int64)
    geoms = carray(capi.voidptr(buf + 8 * h[x.S_GEOMS]), h[I.H_N], np.int64)
    geom_xpos, xpos = x.i64(da + h[x.D_GEOM_XPOS]), x.i64(da + h[x.D_XPOS])
    moved = False
    for k in range(entries[0]):
        geom, body = geoms[entries[1 + 2 * k]], entries[2 + 2 * k]
        for c in range(3):
            moved |= x.f64(geom_xpos + 24 * geom + 8 * c) != x.f64(xpos + 24 * body + 8 * c)
    return moved


@njit(**x.JIT)
def _joint_rows(h):
    """The first of the per-joint message rows (engine/messages.py: entity_messages, after qpos
    entries, dofs, actuators, two rows per sphere pair, dofs and bodies); the wall rows follow
    them, then the sphere rows (radius), then n per wall (:func:`into_wall_row`), then one per
    sphere (:func:`radius_invalid`), then three per ballast (:func:`ballast`)."""
    n, nv = h[I.H_N], h[I.H_NV]
    return h[I.H_NQ] + 2 * nv + h[I.H_NU] + n * (n - 1) + h[I.H_NBODY]


@njit(**x.JIT)
def not_pd_row(m, d, buf, h):
    """The message row of an inertia that is not positive definite: the first joint with a dof
    that has no inertia of its own in MuJoCo's M (its diagonal entry, in d.M, not above 0), or
    the generic row."""
    ma = capi.address_of(m)
    nv = h[I.H_NV]
    rownnz = x.i32s(x.i64(ma + h[x.M_M_ROWNNZ]), nv)
    rowadr = x.i32s(x.i64(ma + h[x.M_M_ROWADR]), nv)
    colind = x.i64(ma + h[x.M_M_COLIND])
    dof_jntid = x.i32s(x.i64(ma + h[x.M_DOF_JNTID]), nv)
    M = x.i64(capi.address_of(d) + h[x.D_M])
    for a in range(nv):
        for k in range(rowadr[a], rowadr[a] + rownnz[a]):
            if x.i32(colind + 4 * k) == a and not x.f64(M + 8 * k) > 0.0:
                return _joint_rows(h) + dof_jntid[a]
    return x.generic(h, x.G_NOT_PD)


@njit(**x.JIT)
def wall_moved(ma, buf, h):
    """The message row of the first wall whose plane geom's ``geom_pos`` or ``geom_quat`` differs
    from those the instance's wall section was made from at init, or -1. Sections "wall_geoms"
    (their geoms) and "wall_frames" (pos, quat of each)."""
    nwalls = h[I.H_WALL]
    geoms = carray(capi.voidptr(buf + 8 * h[x.S_WALL_GEOMS]), nwalls, np.int64)
    frames = x.section(buf, h, x.S_WALL_FRAMES, 7 * nwalls)
    pos, quat = x.i64(ma + h[x.M_GEOM_POS]), x.i64(ma + h[x.M_GEOM_QUAT])
    for w in range(nwalls):
        g = geoms[w]
        moved = False
        for c in range(3):
            moved |= x.f64(pos + 24 * g + 8 * c) != frames[7 * w + c]
        for c in range(4):
            moved |= x.f64(quat + 32 * g + 8 * c) != frames[7 * w + 3 + c]
        if moved:
            return _joint_rows(h) + h[I.H_NJNT] + w
    return -1


@njit(**x.JIT)
def radius_changed(h, buf, radii):
    """Under variant ``exact``: the message row of the first sphere whose radius (``radii``, read
    from geom_size at this evaluation) differs from the one at init (section "radii0"), for
    which its pair tables, near field and degree L were made; else (or another variant) -1."""
    if h[I.H_VARIANT] != EXACT:
        return -1
    n = h[I.H_N]
    radii0 = x.section(buf, h, x.S_RADII0, n)
    for s in range(n):
        if radii[s] != radii0[s]:
            return _joint_rows(h) + h[I.H_NJNT] + h[I.H_WALL] + s
    return -1


@njit(**x.JIT)
def into_wall_row(h, w, s):
    """The message row of sphere s passed into (or behind) wall w: after the radius rows."""
    return _joint_rows(h) + h[I.H_NJNT] + h[I.H_WALL] + h[I.H_N] * (1 + w) + s


@njit(**x.JIT)
def radius_invalid(h, radii):
    """Under every variant: the message row of the first sphere whose radius (``radii``, read
    from geom_size at this evaluation) is not a positive finite number (an edit between steps;
    init refuses it), after the into-wall rows; else -1."""
    n = h[I.H_N]
    for s in range(n):
        if not (radii[s] > 0.0 and radii[s] < np.inf):
            return into_wall_row(h, h[I.H_WALL], s)
    return -1


@njit(**x.JIT)
def not_a_sphere(ma, buf, h):
    """Under every variant: the message row of radius_invalid for the first sphere whose geom is
    no longer a sphere (``geom_type`` edited between steps; init refuses other types), else
    -1."""
    geoms = carray(capi.voidptr(buf + 8 * h[x.S_GEOMS]), h[I.H_N], np.int64)
    types = x.i64(ma + h[x.M_GEOM_TYPE])
    for s in range(h[I.H_N]):
        if x.i32(types + 4 * geoms[s]) != x.GEOM_SPHERE:
            return into_wall_row(h, h[I.H_WALL], s)
    return -1


@inline
def declaration_changed(ma, buf, h):
    """The generic message row when the model stepped declares another fluid than the one init
    set this mjData up from (``mujoco.rollout`` and ``mujoco.batch.Batch`` step many models with
    one mjData), else -1: its sizes (nq, nv, nu, nbody: mjtSize), its instance's config values
    as written (``plugin_attr``: density, variant, bodymass, tolerance, walls) or the tagged
    bodies (``body_plugin``) differ. Section "declaration0": the instance, the length of its
    config bytes, the bytes; "body_plugin0"."""
    sizes_differ = (
        x.i64(ma + h[x.M_NQ]) != h[I.H_NQ]
        or x.i64(ma + h[x.M_NV]) != h[I.H_NV]
        or x.i64(ma + h[x.M_NU]) != h[I.H_NU]
        or x.i64(ma + h[x.M_NBODY]) != h[I.H_NBODY]
    )
    if sizes_differ:
        return x.generic(h, x.G_DECLARATION_CHANGED)
    start = h[x.S_DECLARATION0]
    info = carray(capi.voidptr(buf + 8 * start), 2, np.int64)
    instance, length = info[0], info[1]
    saved = x.u8s(buf + 8 * (start + 2), length)
    first = x.i32(x.i64(ma + h[x.M_PLUGIN_ATTRADR]) + 4 * instance)
    if first + length > x.i64(ma + h[x.M_NPLUGINATTR]):  # (mjtSize)
        return x.generic(h, x.G_DECLARATION_CHANGED)
    attr = x.u8s(x.i64(ma + h[x.M_PLUGIN_ATTR]) + first, length)
    differs = False
    for k in range(length):  # branch-free: it vectorizes
        differs |= attr[k] != saved[k]
    nbody = h[I.H_NBODY]
    tags = x.i32s(x.i64(ma + h[x.M_BODY_PLUGIN]), nbody)
    tags0 = carray(capi.voidptr(buf + 8 * h[x.S_BODY_PLUGIN0]), nbody, np.int64)
    for b in range(nbody):
        differs |= tags[b] != tags0[b]
    return x.generic(h, x.G_DECLARATION_CHANGED) if differs else -1
