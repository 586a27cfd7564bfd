"""numba keys its on-disk cache on each function's own file, so the cfuncs' cache does not see a
change in a module whose compiled functions they link in. access.LAYOUT_KEY hashes those
modules' sources (register._check_cache then clears the cache): every engine module with
compiled functions must be among them, or an edit of it (a git pull) leaves the plugin running
the old code silently."""

from __future__ import annotations

from pathlib import Path

from hydro_plugin.engine import access

ENGINE = Path(access.__file__).resolve().parent
#: modules whose compiled code is their own cfuncs' (numba sees their edits) or that hold none
OWN_CACHE = {"compute.py", "lifecycle.py", "register.py"}


def test_every_linked_engine_module_is_in_the_layout_key() -> None:
    compiled = {
        p.name for p in ENGINE.glob("*.py") if "@njit" in p.read_text() or "@cfunc" in p.read_text()
    }
    missing = compiled - OWN_CACHE - set(access.LINKED_ENGINE_FILES)
    assert not missing, f"add {sorted(missing)} to access.LINKED_ENGINE_FILES"
