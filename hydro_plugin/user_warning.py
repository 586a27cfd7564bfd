"""Warnings attributed to the user's line: the first caller outside the packages it goes through.

The plugin's warnings are raised deep inside it, often from a MuJoCo callback (a model compiled,
an mjData made, a step), so no fixed ``stacklevel`` names the user's code on every path. This
walks the stack past the frames of ``hydro_plugin`` and ``mjcf``, and of the Python parts of
``mujoco`` and ``dm_control`` that call into it (``mujoco.batch``, ``mujoco.rollout``,
dm_control's ``Physics``), instead.
"""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path


def _folder(package: str) -> str | None:
    """The folder of an importable package, with a trailing separator (not imported)."""
    spec = importlib.util.find_spec(package)
    return f"{Path(spec.origin).resolve().parent}/" if spec and spec.origin else None


#: The packages whose frames a warning skips.
_SKIPPED = tuple(
    folder for folder in map(_folder, ("hydro_plugin", "mjcf", "mujoco", "dm_control")) if folder
)


def warn(text: str, category: type[Warning] = RuntimeWarning) -> None:
    """``warnings.warn(text, category)``, attributed to the nearest caller outside the skipped
    packages (the outermost frame if every frame is theirs)."""
    frame = sys._getframe(1)
    level = 2  # the caller of this function
    while frame.f_back is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(
        _SKIPPED
    ):
        frame = frame.f_back
        level += 1
    warnings.warn(text, category, stacklevel=level)
