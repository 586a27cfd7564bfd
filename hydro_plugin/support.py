"""What the fluid plugin supports in a compiled model: integrators, joints, options.

:func:`unsupported` (every check, for the Python API) and :func:`unsupported_structure` (what
the engine plugin checks once at init; the options it checks at every evaluation) return the
message that names what is not supported, or None. :func:`constant_centre_jacobian` tells the
engine when a sphere's centre Jacobian is computed once per mjData.
"""

from __future__ import annotations

import ctypes
import functools

import mujoco
import numpy as np

from hydro_plugin.declaration import ModelView, instances

_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
SUPPORTED_INTEGRATORS = {
    int(mujoco.mjtIntegrator.mjINT_EULER): "Euler",
    int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
    int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
    int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast",
}


def translation_only(model: mujoco.MjModel | int, body: int) -> bool:
    """Whether every joint between the world and `body` is a slide joint (then the centre
    Jacobian of a sphere on `body` is constant)."""
    view = ModelView(model if isinstance(model, int) else model._address)
    m = view.m
    parent = view.array("body_parentid", m.nbody)
    jntadr = view.array("body_jntadr", m.nbody)
    jntnum = view.array("body_jntnum", m.nbody)
    jtype = view.array("jnt_type", m.njnt)
    b = body
    while b > 0:
        if any(int(jtype[j]) != _SLIDE for j in range(int(jntadr[b]), int(jntadr[b] + jntnum[b]))):
            return False
        b = int(parent[b])
    return True


def constant_centre_jacobian(model: mujoco.MjModel | int, body: int, geom: int) -> bool:
    """Whether the centre Jacobian of the sphere geom `geom` on `body` is constant: every joint
    above it is a slide joint (:func:`translation_only`), or the body's only joint is a free
    joint and the geom's centre is the body's origin (the free joint's translation moves it with
    the identity, its rotation not at all). Then J' q' = 0 as well."""
    if translation_only(model, body):
        return True
    view = ModelView(model if isinstance(model, int) else model._address)
    m = view.m
    jntadr = int(view.array("body_jntadr", m.nbody)[body])
    if int(view.array("body_jntnum", m.nbody)[body]) != 1 or jntadr < 0:
        return False
    if int(view.array("jnt_type", m.njnt)[jntadr]) != int(mujoco.mjtJoint.mjJNT_FREE):
        return False
    pos = view.array("geom_pos", 3 * m.ngeom, ctypes.c_double)[3 * geom : 3 * geom + 3]
    return bool(np.all(pos == 0.0)) and translation_only(
        model, int(view.array("body_parentid", m.nbody)[body])
    )


def unsupported(model: mujoco.MjModel | int) -> str | None:
    """Why the plugin cannot integrate this model exactly as it is now, or None.

    :func:`unsupported_structure`, and the options the plugin checks at every evaluation: a
    known integrator, no sleeping islands (the fluid couples every sphere), no noslip
    post-processing and no elliptic friction cones (the constrained solve under the fluid's
    inertia needs MuJoCo's piecewise-quadratic constraint costs).
    """
    view = ModelView(model if isinstance(model, int) else model._address)
    m = view.m
    if int(m.opt.integrator) not in SUPPORTED_INTEGRATORS:
        return integrator_message(int(m.opt.integrator))
    if m.opt.noslip_iterations > 0:
        return (
            "the noslip solver post-processes constraint forces with MuJoCo's inertia alone; "
            "the fluid plugin needs noslip_iterations = 0"
        )
    condim = view.array("geom_condim", m.ngeom)
    if int(m.opt.cone) == int(mujoco.mjtCone.mjCONE_ELLIPTIC) and np.any(condim > 1):
        return (
            "contacts with friction and elliptic cones: the fluid plugin solves constraints "
            'under the fluid\'s inertia for pyramidal cones (<option cone="pyramidal"/>) and '
            "frictionless contacts"
        )
    if m.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP):
        return (
            "the fluid plugin couples every sphere, so sleeping islands (enable 'sleep') are "
            "not supported"
        )
    return unsupported_structure(view.address)


def unsupported_structure(model: mujoco.MjModel | int) -> str | None:
    """What in the model itself the plugin cannot integrate exactly, or None: a model with
    tendons where this MuJoCo does not export ``mj_tendonBias`` (the bias force of tendon
    armature, which the plugin adds to ``mj_rne``'s as MuJoCo does). Polynomial damping and
    tendon armature are supported (engine/integrator.py, engine/compute.py)."""
    from hydro_plugin.engine import capi  # the C functions the compiled plugin calls

    view = ModelView(model if isinstance(model, int) else model._address)
    if view.m.ntendon > 0 and capi.address("mj_tendonBias") == 0:
        return (
            "model has tendons, and this MuJoCo does not export mj_tendonBias, the bias force "
            "of tendon armature that the fluid plugin must add to its smooth forces"
        )
    return passive_plugin_after(view, _capabilities(view))


def _capabilities(view: ModelView) -> list[int]:
    """The capability flags of each plugin instance's plugin (mjpPlugin.capabilityflags)."""
    from hydro_plugin.engine import capi
    from hydro_plugin.engine.register import _Plugin

    slots = view.array("plugin", view.m.nplugin)
    return [
        _Plugin.from_address(capi.LIB.mjp_getPluginAtSlot(int(slot))).capabilityflags
        for slot in slots
    ]


def passive_plugin_after(view: ModelView, capabilities: list[int]) -> str | None:
    """The message for another passive plugin instance placed after the fluid's, or None.
    MuJoCo runs passive plugins in instance order, and the fluid's coupled solve uses the
    passive forces summed before it: a later one's force would act without the fluid's
    inertia."""
    ours = instances(view)
    passive = int(mujoco.mjtPluginCapabilityBit.mjPLUGIN_PASSIVE)
    for i, flags in enumerate(capabilities):
        if ours and i > ours[0] and i not in ours and flags & passive:
            return (
                f"passive plugin instance '{view.name('plugin', i)}' comes after the fluid's "
                f"'{view.name('plugin', ours[0])}': MuJoCo runs passive plugins in order, so its "
                f"force would act without the fluid's inertia; declare it before the fluid's "
                f"instance in <extension>"
            )
    return None


@functools.cache
def integrator_message(integrator: int) -> str:
    """What the plugin says of an integrator it does not support (cached: every mjData's
    message table holds one row per integrator code)."""
    try:
        name = mujoco.mjtIntegrator(integrator).name.removeprefix("mjINT_")
    except ValueError:
        name = "an integrator code unknown to this MuJoCo"
    return (
        f"the fluid's coupled solve supports the Euler, RK4, implicit and implicitfast "
        f"integrators, not {name}: it must form the matrix the integrator solves with"
    )
