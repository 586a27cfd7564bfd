"""Tables built at load, kept on disk so that the next process reads them instead.

The ``exact`` variant builds, per radius ratio and degree, tables of converged solves (a
two-sphere table: about 2 s; a close pair's reduction table: 1-5 s; their degree-only data), and
the many-body solve chooses its degree at qpos0 with dense solves (hydro_plugin.manybody_degree).
Every process that compiles such a model builds them again: a test run or a sweep on several
worker processes, a dm_control environment per process. :func:`on_disk` keeps a builder's
arrays in a cache directory instead, one ``.npz`` per call:

- where: ``$COUPLED_SPHERES_CACHE`` if set (``off`` turns the cache off), else
  ``$XDG_CACHE_HOME/coupled-spheres`` or ``~/.cache/coupled-spheres``;
- keyed by the builder's name and arguments (their ``repr``, so floats exactly) under a
  fingerprint of the source of :mod:`hydro_plugin.exact` and :mod:`hydro_plugin.kernel`, the
  Python, numpy and scipy versions: a change to any of that code is a miss, never a stale hit;
- written atomically (a temporary file in the same folder, then ``os.replace``), so a crash or
  a concurrent writer leaves a whole file or none; a file that does not read back whole (wrong
  key, fewer arrays, a non-finite value) is built again and replaced;
- the folders of other fingerprints are removed when a new one is made, but the most recently
  used one (another checkout may still use it);
- a directory that cannot be written: one RuntimeWarning per process, then the tables are
  built as before. The results never depend on the cache, only the time to load.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
import scipy

from hydro_plugin import user_warning
from hydro_plugin.atomic_files import replace_atomically

#: The environment variable naming the cache directory (``off``: no cache).
CACHE_ENV = "COUPLED_SPHERES_CACHE"
#: Fingerprint folders kept besides the current one (the test suite fills about 400 MB).
KEEP_OTHERS = 1

F = TypeVar("F", bound=Callable)
_state: dict = {"warned": False, "pruned": False}


def cache_root() -> Path | None:
    """The cache directory (not created here), or None when the cache is off (by
    CACHE_ENV, or where the package has no source files to key on)."""
    value = os.environ.get(CACHE_ENV)
    if value is not None and value.strip().lower() in ("off", "0", ""):
        return None
    if not fingerprint():
        return None
    if value is not None:
        return Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache")
    return Path(base) / "coupled-spheres"


@functools.cache
def fingerprint() -> str:
    """A digest of everything the cached tables depend on: the source files of the exact and
    kernel packages, and the Python, numpy and scipy versions."""
    digest = hashlib.sha256()
    digest.update(f"{sys.version_info[:3]} {np.__version__} {scipy.__version__}".encode())
    package = Path(__file__).resolve().parent.parent
    sources = [p for folder in ("exact", "kernel") for p in sorted((package / folder).glob("*.py"))]
    if not sources:  # no source to key on (a build without .py files): no cache
        return ""
    for path in sources:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:20]


def _warn_once(root: Path, exc: OSError) -> None:
    if not _state["warned"]:
        _state["warned"] = True
        user_warning.warn(
            f"cannot write the fluid plugin's table cache in {root} ({exc.strerror or exc}): "
            f"tables are built in each process; set {CACHE_ENV} to a writable directory, or "
            f"to 'off'"
        )


def _prune(root: Path, current: Path) -> None:
    """Remove fingerprint folders beyond the KEEP_OTHERS most recently used besides current."""
    if _state["pruned"]:
        return
    _state["pruned"] = True
    others = [p for p in root.iterdir() if p.is_dir() and p != current]
    others.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for old in others[KEEP_OTHERS:]:
        shutil.rmtree(old, ignore_errors=True)


def _read(path: Path, key: str) -> tuple[np.ndarray, ...] | None:
    """The arrays of a whole, matching file, or None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            arrays = tuple(np.array(z[f"a{k}"]) for k in range(int(z["count"])))
    except Exception:  # noqa: BLE001 - whatever does not read back whole is built again
        return None
    if not all(np.isfinite(a).all() for a in arrays):
        return None
    return arrays


def _write(path: Path, key: str, arrays: tuple[np.ndarray, ...]) -> None:
    def save(tmp: Path) -> None:  # through a handle: savez would add .npz to a path
        with open(tmp, "wb") as fh:
            named = {f"a{k}": a for k, a in enumerate(arrays)}
            np.savez(fh, key=np.array(key), count=np.array(len(arrays)), **named)

    replace_atomically(path, save)


def load_or_build(
    name: str, args: tuple, build: Callable[[], tuple[np.ndarray, ...]]
) -> tuple[np.ndarray, ...]:
    """build()'s float arrays, read from the cache when a whole file of (name, args) is there,
    else built and stored. The arrays returned are read-only."""
    root = cache_root()
    arrays = None
    key = f"{name}{args!r}"
    if root is not None:
        folder = root / fingerprint()
        path = folder / f"{name}-{hashlib.sha256(key.encode()).hexdigest()[:24]}.npz"
        arrays = _read(path, key)
    if arrays is None:
        arrays = tuple(np.ascontiguousarray(a, dtype=float) for a in build())
        if root is not None:
            try:
                new = not folder.is_dir()
                folder.mkdir(parents=True, exist_ok=True)
                if new:
                    _prune(root, folder)
                _write(path, key, arrays)
            except OSError as exc:
                _warn_once(root, exc)
    else:
        with contextlib.suppress(OSError):  # a cache one may read but not write
            os.utime(folder)  # most recently used (for _prune)
    for a in arrays:
        a.setflags(write=False)
    return arrays


def on_disk(name: str) -> Callable[[F], F]:
    """Decorator: keep the float arrays `fn(*args)` returns (one array, or a tuple of two or
    more) in the cache under `name` and the positional arguments (plain numbers)."""

    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def cached(*args):  # noqa: ANN202
            def build() -> tuple[np.ndarray, ...]:
                out = fn(*args)
                return (out,) if isinstance(out, np.ndarray) else tuple(out)

            plain = tuple(a.item() if isinstance(a, np.generic) else a for a in args)
            arrays = load_or_build(name, plain, build)
            return arrays[0] if len(arrays) == 1 else arrays

        return cached  # type: ignore[return-value]

    return wrap
