"""What the many-body solve keeps from one call to the next, for copies, resets and pickles.

:func:`hydro_plugin.kernel.manybody.manybody_terms` starts its sweeps from the secant prediction
of its last two solutions (kernel.manybody_solve.warm_start), kept in its scratch with their
centres. A solve from another start lands on other last bits, within the solve's tolerance, so
an mjData that is to continue a run bit for bit needs them: mj_copyData carries them
(:func:`carry_solution`, engine/lifecycle.py), mj_resetData drops them (:func:`forget_solution`),
and a pickle saves and restores them (:func:`saved_solution`, :func:`restore_solution`,
engine/pickling.py).
"""

from __future__ import annotations

import numpy as np

from hydro_plugin.kernel.jit import kernel
from hydro_plugin.kernel.manybody import _offsets, tables_for


@kernel
def carry_solution(source, target):
    """target's next solve starts as source's would: the degree tables, the kept solutions and
    their centres of scratch `source` go to `target` (both scratches of one model's instance,
    so of one size)."""
    L, n = int(source[0]), int(source[1])
    if L == 0:  # never solved: target starts fresh too
        target[2] = 0.0
        return
    o = _offsets(n, L)
    target[: o[6]] = source[: o[6]]  # header and degree tables
    target[o[8] : o[9]] = source[o[8] : o[9]]  # the last solution X
    target[o[22] : o[24]] = source[o[22] : o[24]]  # the one before, and both centres


@kernel
def forget_solution(scratch):
    """The next solve starts from the isolated spheres, as in a new mjData (mj_resetData)."""
    scratch[2] = 0.0


def saved_solution(scratch: np.ndarray) -> np.ndarray:
    """[L, n, kept, X, the solution before, both centres] of the scratch (a copy; empty when
    nothing is kept)."""
    L, n = int(scratch[0]), int(scratch[1])
    if L == 0 or scratch[2] == 0.0:
        return np.zeros(0)
    o = _offsets(n, L)
    return np.concatenate([scratch[:3], scratch[o[8] : o[9]], scratch[o[22] : o[24]]])


def restore_solution(scratch: np.ndarray, saved: np.ndarray) -> None:
    """Put a :func:`saved_solution` into a scratch of the same instance (its degree tables are
    made first, which would otherwise drop the kept solutions at the next solve); nothing for
    a scratch too short for its n and L (saved by another version's choice of degree)."""
    if saved.size == 0:
        return
    L, n = int(saved[0]), int(saved[1])
    o = _offsets(n, L)
    if o[27] > scratch.shape[0] or saved.size != 3 + (o[9] - o[8]) + (o[24] - o[22]):
        return
    tables_for(n, L, o, scratch)
    k = o[9] - o[8]
    scratch[2] = saved[2]
    scratch[o[8] : o[9]] = saved[3 : 3 + k]
    scratch[o[22] : o[24]] = saved[3 + k :]
