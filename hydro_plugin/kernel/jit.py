"""The one compilation rule for the physics kernel.

Every kernel function is plain Python that numba compiles with ``nogil`` (so the engine plugin
runs it without the GIL) and ``cache`` (compiled once per machine). With ``NUMBA_DISABLE_JIT=1``
the same functions run as ordinary Python: the test suite does that to check that the compiled
plugin and the Python API run one source.
"""

from __future__ import annotations

import numba

kernel = numba.njit(cache=True, nogil=True, error_model="numpy")

#: The same, inlined into its callers at numba's IR level: for the small per-pair helpers that
#: the loops over pairs call (LLVM left them as calls, a third of the loop's time), and for the
#: functions the engine plugin's evaluation runs on its common path: a numba function that takes
#: arrays and is not inlined increfs and decrefs them through calls into numba's runtime (calls
#: LLVM cannot remove or see through, even for the plugin's buffer views, which own no memory);
#: inlined, the caller's refcount pass drops them.
inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
