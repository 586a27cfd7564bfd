"""The ideal fluid (Lamb's added mass and coupling) for MuJoCo models of rigid spheres.

The fluid is a MuJoCo engine plugin, ``coupled_spheres.fluid``, declared in MJCF
(:mod:`mjcf.schema`). Importing this package registers it; so does ``import mujoco`` alone once
the package is installed (entry point ``mujoco.plugins``). A model that declares it carries the
fluid everywhere MuJoCo steps it: ``mj_step``, ``mujoco.rollout``, ``mujoco.batch.Batch``,
dm_control, the viewer. There is nothing to install::

    import mujoco, mjcf
    model = mjcf.load("line")
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)

- :mod:`hydro_plugin.kernel`: the physics (coefficients, fluid inertia, coupled solve), once;
- :mod:`hydro_plugin.engine`: the plugin (layouts, C API, compiled compute, registration);
- :mod:`hydro_plugin.declaration`: reading and checking a model's fluid declaration;
- :mod:`hydro_plugin.state`: generalized inertia, energy, momentum, initial states;
- :mod:`hydro_plugin.sensors`: the fluid's force on each sphere, and MuJoCo's force and torque
  sensors corrected for it;
- :func:`upgrade_xml`: files in the old ``<custom>`` form to the plugin form.
"""

from __future__ import annotations

from hydro_plugin import sensors
from hydro_plugin.compat import FluidHandle, install, installed
from hydro_plugin.declaration import (
    DeclarationError,
    FluidModel,
    FluidSphere,
    LegacyDeclarationError,
)
from hydro_plugin.declaration import read as read_fluid_model
from hydro_plugin.engine.register import jit_disabled, register
from hydro_plugin.loading import load_model
from hydro_plugin.state import check
from mjcf.upgrade import UpgradeError, upgrade_xml

if not jit_disabled():
    register()

__all__ = [
    "DeclarationError",
    "FluidHandle",
    "FluidModel",
    "FluidSphere",
    "LegacyDeclarationError",
    "UpgradeError",
    "check",
    "install",
    "installed",
    "load_model",
    "read_fluid_model",
    "register",
    "sensors",
    "upgrade_xml",
]
