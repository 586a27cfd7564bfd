"""``install()`` and ``installed()`` for code written before the fluid became an engine plugin.

The fluid is now part of the model (its MJCF declares the plugin), so there is nothing to
install. These keep such code running: they check the model's declaration, return a handle whose
``uninstall()`` does nothing, and warn (DeprecationWarning). An old-form model (``<custom>``) raises
an error that names the converter.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco

from hydro_plugin.declaration import FluidModel
from hydro_plugin.state import check


@dataclass(frozen=True)
class FluidHandle:
    """What ``install`` returns: the model's fluid declaration (``.fluid``)."""

    fluid: FluidModel
    active: bool = True

    def uninstall(self) -> None:
        """Nothing to do: the fluid belongs to the model."""

    def __enter__(self) -> FluidHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def _deprecated(name: str, stacklevel: int) -> None:
    warnings.warn(
        f"hydro_plugin.{name} is no longer needed: the fluid is a MuJoCo engine plugin declared "
        f"in the model; use hydro_plugin.check(model) to validate it",
        DeprecationWarning,
        stacklevel=stacklevel + 1,
    )


def install(model: mujoco.MjModel, implementation: str | None = None) -> FluidHandle:
    """Deprecated: check `model`'s fluid declaration and return a handle (nothing to install)."""
    _deprecated("install", stacklevel=2)
    return FluidHandle(check(model))


@contextmanager
def installed(model: mujoco.MjModel, implementation: str | None = None) -> Iterator[FluidHandle]:
    """Deprecated context-manager form of :func:`install`."""
    _deprecated("installed", stacklevel=3)
    yield FluidHandle(check(model))
