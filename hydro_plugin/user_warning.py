"""Warnings attributed to the user's line: the first caller outside this project's packages.

The plugin's warnings are raised deep inside it, often from a MuJoCo callback (a model compiled,
an mjData made, a step), so no fixed ``stacklevel`` names the user's code on every path. This
walks the stack past the frames of ``hydro_plugin`` and ``mjcf`` instead.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

#: The packages whose frames a warning skips (their folders, with a trailing separator).
_ROOT = Path(__file__).resolve().parent.parent
_OURS = tuple(f"{_ROOT / package}/" for package in ("hydro_plugin", "mjcf"))


def _ours(filename: str) -> bool:
    return filename.startswith(_OURS)


def warn(text: str, category: type[Warning] = RuntimeWarning) -> None:
    """``warnings.warn(text, category)``, attributed to the nearest caller outside
    ``hydro_plugin`` and ``mjcf`` (the outermost frame if every frame is theirs)."""
    frame = sys._getframe(1)
    level = 2  # the caller of this function
    while frame.f_back is not None and _ours(str(Path(frame.f_code.co_filename).resolve())):
        frame = frame.f_back
        level += 1
    warnings.warn(text, category, stacklevel=level)
