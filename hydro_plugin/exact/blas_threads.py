"""One BLAS thread while the exact solvers run (coaxial, multipole, table).

Why: the table of a radius ratio is hundreds of dense solves of size 50-800, an N-sphere solve
a few of size up to a few thousand. OpenBLAS threads
do not speed these up, and on a loaded machine (other processes on the cores) they spin and
make the build 5-10 times slower (measured: the test module 52 s against 9 s). This does what
threadpoolctl does for numpy's bundled OpenBLAS only, through its public
``openblas_set_num_threads`` entry points, and is a no-op where they are not found (another
BLAS, another build), so results never depend on it; only speed does.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from collections.abc import Iterator

import numpy as np

_NAMES = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


def _find() -> tuple | None:
    libs = os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs")
    for path in glob.glob(os.path.join(libs, "*openblas*")):
        try:
            lib = ctypes.CDLL(path)  # already loaded by numpy: the same handle
        except OSError:
            continue
        for get, set_ in _NAMES:
            if hasattr(lib, get) and hasattr(lib, set_):
                getf, setf = getattr(lib, get), getattr(lib, set_)
                getf.restype = ctypes.c_int
                setf.argtypes = [ctypes.c_int]
                return getf, setf
    return None


_API = _find()


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with numpy's OpenBLAS on one thread, restoring the count afterwards."""
    if _API is None:
        yield
        return
    get, set_ = _API
    before = get()
    set_(1)
    try:
        yield
    finally:
        set_(before)
