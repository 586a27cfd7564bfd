"""Ideal-fluid (Lamb) added-mass and coupling forces for MuJoCo models of rigid spheres.

    import mjcf, hydro_plugin
    model = mjcf.load("line")
    plugin = hydro_plugin.install(model)   # per model; plugin.uninstall() removes it
    # implementation="compiled" (or "auto"): the numba callback of hydro_plugin.compiled

The physics is in :mod:`hydro_plugin.lamb` (coefficients, Eqs. 3-4, 9-10) and
:mod:`hydro_plugin.forces` (generalized forces, Eqs. 11-12); the integration scheme and
installation in :mod:`hydro_plugin.callback`; momentum, energy and initial states in
:mod:`hydro_plugin.state`.
"""

from hydro_plugin.callback import (
    IMPLEMENTATIONS,
    FluidPlugin,
    check_model,
    install,
    installed,
    plugin_for,
    suspended,
    uninstall,
)
from hydro_plugin.fluid_model import FluidModel, FluidSphere, read_fluid_model

__all__ = [
    "IMPLEMENTATIONS",
    "FluidModel",
    "FluidPlugin",
    "FluidSphere",
    "check_model",
    "install",
    "installed",
    "plugin_for",
    "read_fluid_model",
    "suspended",
    "uninstall",
]
