"""Compiling MJCF with the fluid, old files included.

:func:`load_model` compiles a file or an XML string. A file in an older form (the ``<custom>``
declaration, which MuJoCo alone cannot see, or ``bodymass="shell+added"``, which the plugin
refuses) is converted with :func:`mjcf.upgrade.upgrade_xml`, with a warning that names the
converter, so the file can be converted once for good.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco

from hydro_plugin import user_warning
from mjcf import upgrade


def load_model(source: str | os.PathLike) -> mujoco.MjModel:
    """Compile MJCF `source` (a path, or XML text) with its fluid; old files are converted."""
    path = Path(source) if not str(source).lstrip().startswith("<") else None
    text = path.read_text() if path is not None else str(source)
    if upgrade.is_legacy(text):
        where = f"'{path}'" if path is not None else "the XML text"
        user_warning.warn(
            f"{where} declares the fluid in an older form; converted on the fly. Convert "
            f"it once with `python -m hydro_plugin.upgrade {path or 'FILE'}` "
            f"(or hydro_plugin.upgrade_xml)",
            DeprecationWarning,
        )
        text = upgrade.upgrade_xml(text)
    if path is None:
        return mujoco.MjModel.from_xml_string(text)
    # compile from the file's folder so relative includes and assets resolve
    spec = mujoco.MjSpec.from_string(text)
    spec.modelfiledir = str(path.resolve().parent)
    return spec.compile()
