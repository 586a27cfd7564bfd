"""Register the fluid as MuJoCo engine plugin ``coupled_spheres.fluid``.

:func:`register` is idempotent. It runs when :mod:`hydro_plugin` is imported and, through the
entry point ``coupled_spheres`` of the group ``mujoco.plugins`` (pyproject.toml), when ``mujoco``
itself is imported, so an XML file that declares the plugin compiles with MuJoCo alone. The
struct layout is checked first (:func:`hydro_plugin.engine.layout.check`): a MuJoCo whose structs
differ from what ``mujoco.introspect`` says raises an error naming its version instead of
registering.
"""

from __future__ import annotations

import ctypes
import os

import mujoco

from mjcf import schema

_REGISTERED: list[object] = []  # the struct and everything it points to, kept alive


class _Plugin(ctypes.Structure):
    """mjpPlugin (mjplugin.h): the fields up to the SDF callbacks, all function pointers."""

    _fields_ = [
        ("name", ctypes.c_char_p),
        ("nattribute", ctypes.c_int),
        ("attributes", ctypes.POINTER(ctypes.c_char_p)),
        ("capabilityflags", ctypes.c_int),
        ("needstage", ctypes.c_int),
    ] + [
        (name, ctypes.c_void_p)
        for name in (
            "nstate",
            "nsensordata",
            "init",
            "destroy",
            "copy",
            "reset",
            "compute",
            "advance",
            "visualize",
            "actuator_act_dot",
            "sdf_distance",
            "sdf_gradient",
            "sdf_staticdistance",
            "sdf_attribute",
            "sdf_aabb",
        )  # fmt: skip
    ]


def _check_struct() -> None:
    from hydro_plugin.engine import layout

    fields = [f.name for f in layout.structs.STRUCTS["mjpPlugin"].fields]
    ours = [name for name, _ in _Plugin._fields_]
    if fields != ours:
        raise layout.LayoutError(
            f"the fluid plugin cannot register with MuJoCo {mujoco.__version__}: mjpPlugin has "
            f"fields {fields}, expected {ours}"
        )


def _check_cache(*modules) -> None:
    """Refuse compiled code that numba loaded from an on-disk cache made from an older layout.

    numba keys its cache on each function's own source file, so constants frozen from another
    module (the buffer layout in instance.py, the tree table of trees.py) can be stale after
    that module changed, in the cfuncs and in every compiled function they call. The cache of
    every compiled function of the engine and the kernel is cleared (a callee loaded from a
    stale cache would read the buffer with the old layout), and the error asks for a restart,
    which then recompiles."""
    import sys

    from hydro_plugin.engine import access

    stale = [m.__name__ for m in modules if m.compiled_layout_key() != access.LAYOUT_KEY]
    if not stale:
        return
    linked = [
        module
        for name, module in list(sys.modules.items())
        if name.startswith(("hydro_plugin.engine.", "hydro_plugin.kernel."))
    ]
    for module in linked:
        for value in vars(module).values():
            cache = getattr(value, "_cache", None)
            if cache is not None and hasattr(cache, "flush"):
                cache.flush()
    raise RuntimeError(
        f"the fluid plugin's compiled code in numba's cache is older than its layout "
        f"({', '.join(stale)}); the cache has been cleared: restart Python to recompile"
    )


def jit_disabled() -> bool:
    """Whether numba runs as plain Python (NUMBA_DISABLE_JIT): no compiled plugin then."""
    return os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")


def register() -> int:
    """Register the plugin with MuJoCo (once per process); returns its slot."""
    from hydro_plugin.declaration import plugin_slot

    slot = plugin_slot()
    if slot >= 0:
        return slot
    if jit_disabled():
        raise RuntimeError(
            "the fluid plugin is compiled with numba; it cannot register with NUMBA_DISABLE_JIT=1"
        )
    from hydro_plugin.engine import (
        access,
        capi,
        compute,
        instance,
        layout,
        lifecycle,
        pickling,
        stepping,
    )  # fmt: skip

    _check_cache(access, compute, lifecycle, stepping)
    if "mjpPlugin" in layout.structs.STRUCTS:
        _check_struct()
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint type="slide" damping="0.5"/><geom size="1"/>'
        '</body></worldbody><actuator><motor joint="0"/></actuator></mujoco>'.replace(
            'joint="0"', 'joint="j"'
        ).replace('type="slide"', 'name="j" type="slide"')
    )
    data = mujoco.MjData(model)
    model.opt.timestep, data.time = 0.0123, 4.5
    layout.check(model, data)

    names = (ctypes.c_char_p * len(schema.ATTRIBUTES))(*(a.encode() for a in schema.ATTRIBUTES))
    plugin = _Plugin()
    plugin.name = schema.PLUGIN_NAME.encode()
    plugin.nattribute = len(schema.ATTRIBUTES)
    plugin.attributes = names
    plugin.capabilityflags = int(mujoco.mjtPluginCapabilityBit.mjPLUGIN_PASSIVE)
    plugin.needstage = int(mujoco.mjtStage.mjSTAGE_VEL)
    plugin.nstate = lifecycle.nstate.address
    plugin.init = ctypes.cast(instance.init, ctypes.c_void_p).value
    plugin.destroy = lifecycle.destroy.address
    plugin.copy = lifecycle.copy.address
    plugin.reset = lifecycle.reset.address
    plugin.compute = compute.compute.address
    plugin.advance = stepping.advance.address
    capi.LIB.mjp_registerPlugin.argtypes = [ctypes.POINTER(_Plugin)]
    capi.LIB.mjp_registerPlugin.restype = ctypes.c_int
    slot = capi.LIB.mjp_registerPlugin(ctypes.byref(plugin))
    _REGISTERED.extend([plugin, names])
    pickling.register()
    return slot


def entry_point() -> None:
    """The ``mujoco.plugins`` entry point (mujoco calls it while it is being imported)."""
    if not jit_disabled():
        register()
