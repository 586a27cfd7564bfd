"""The fluid declaration in an MjSpec: declare, tag, read back, remove (names in mjcf.schema)."""

from __future__ import annotations

import mujoco

from mjcf import schema


def declare_fluid(
    spec: mujoco.MjSpec,
    rho: float,
    variant: str = schema.DEFAULT_VARIANT,
    instance: str = schema.INSTANCE_NAME,
) -> mujoco.MjsPlugin:
    """Declare the fluid in `spec`: an instance of the plugin with density, variant, bodymass."""
    spec.activate_plugin(schema.PLUGIN_NAME)
    plugin = spec.add_plugin(name=instance, plugin_name=schema.PLUGIN_NAME, active=True)
    plugin.config = {
        schema.DENSITY: repr(float(rho)),
        schema.VARIANT: variant,
        schema.BODYMASS: schema.DEFAULT_BODYMASS,
    }
    return plugin


def tag_fluid_sphere(body: mujoco.MjsBody, instance: str = schema.INSTANCE_NAME) -> None:
    """Make `body` a sphere of fluid `instance` (``<plugin instance="..."/>`` in MJCF)."""
    body.plugin.name = instance
    body.plugin.plugin_name = schema.PLUGIN_NAME
    body.plugin.active = True


def fluid_density(spec: mujoco.MjSpec, instance: str = schema.INSTANCE_NAME) -> float:
    """The density declared by fluid `instance` of `spec`."""
    for plugin in spec.plugins:
        if plugin.name == instance and plugin.plugin_name == schema.PLUGIN_NAME:
            return float(plugin.config[schema.DENSITY])
    raise ValueError(f"spec declares no fluid instance {instance!r}")


def remove_fluid(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """`spec` without its fluid: the plugin instances and body tags removed, masses kept.

    What remains is the same mechanism in vacuum, its spheres still carrying their ballast (the
    isolated added masses, see :mod:`mjcf.schema`): the baseline against which the fluid's cost
    and effect are measured."""
    for body in spec.bodies:
        if body.plugin.active and body.plugin.plugin_name in ("", schema.PLUGIN_NAME):
            body.plugin.active = False
            body.plugin.name = ""
            body.plugin.plugin_name = ""
    for plugin in list(spec.plugins):
        if plugin.plugin_name == schema.PLUGIN_NAME:
            spec.delete(plugin)
    return spec
