"""MJCF models of the paper's four configurations and of a three-sphere swimmer, and their
programmatic builder.

``mjcf.path("line")`` is the installed XML file; ``mjcf.load("line")`` compiles it;
``mjcf.builder`` builds any variant with `mujoco.MjSpec`. See :mod:`mjcf.schema` for the fluid
declaration that :mod:`hydro_plugin` reads, and :mod:`mjcf.upgrade` for old files.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco

from mjcf import swimmer3
from mjcf.builder import PAPER_MODELS

#: Names of the shipped models of the paper: line, line_compliant, perpendicular, planar.
MODEL_NAMES: tuple[str, ...] = tuple(PAPER_MODELS)
#: Every shipped model: the paper's and the three-sphere swimmer (:mod:`mjcf.swimmer3`).
SHIPPED: tuple[str, ...] = (*MODEL_NAMES, swimmer3.NAME)


def path(name: str) -> Path:
    """Path of the shipped MJCF file of model `name` (works from an installed wheel)."""
    if name not in SHIPPED:
        raise KeyError(f"unknown model {name!r}; available: {', '.join(SHIPPED)}")
    resource = resources.files(__name__).joinpath(f"{name}.xml")
    return Path(str(resource))


def load(name: str) -> mujoco.MjModel:
    """Compile the shipped MJCF model `name` (its fluid plugin registers on ``import mujoco``
    once the package is installed, and on ``import hydro_plugin``)."""
    return mujoco.MjModel.from_xml_path(str(path(name)))


__all__ = ["MODEL_NAMES", "SHIPPED", "path", "load"]
