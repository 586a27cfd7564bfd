"""Files replaced whole or not at all (the table cache, the main job's report and figures)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Files get the mode a plain open() would give them (mkstemp makes them 0600).
_FILE_MODE = 0o666 & ~_umask()


def replace_atomically(path: Path, write: Callable[[Path], None]) -> Path:
    """Run ``write(tmp)`` on a temporary file in `path`'s folder, then ``os.replace`` it onto
    `path`: `path` is either its old content or the whole new one, never a partial file (a crash
    or a full disk leaves the old file and no temporary one)."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
