"""Invariants of the reference's solutions: energy, total momentum, each sphere's momentum."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from comparisons.reference.derivation import compiled, params
from comparisons.reference.equations import Equations
from comparisons.reference.system import ReferenceSolution, ReferenceSystem


def _per_sample(system: ReferenceSystem, sol: ReferenceSolution, fn: Callable) -> list:
    n = sol.t.size
    npos = 2 * system.dim
    X = np.asarray(sol.p, dtype=float).reshape(n, npos)
    V = np.asarray(sol.v, dtype=float).reshape(n, npos)
    P = params(system)
    zero = [0.0, 0.0]
    return [
        fn(list(X[j]), list(V[j]), list(sol.s[j]), list(sol.s_dot[j]), zero, P) for j in range(n)
    ]


def energy(system: ReferenceSystem, sol: ReferenceSolution) -> np.ndarray:
    """Total mechanical energy ``T_fluid + T_mu + V`` at each sample, shape ``(n,)``.

    ``T_fluid`` is Eq. 3 (line) or Eq. 12 (planar) including the shells and the isolated added
    masses, ``T_mu`` is Eq. 5 / Eq. 15 (generalized) and ``V`` the springs of Eq. 7. It is
    conserved when no commanded mass moves and no damper acts.
    """
    return np.array(_per_sample(system, sol, compiled(system).energy), dtype=float)


def momentum(system: ReferenceSystem, sol: ReferenceSolution) -> np.ndarray:
    """Total linear momentum ``sum_i dL/dp_i'`` at each sample, shape ``(n, dim)``.

    ``L`` depends on the sphere positions only through their difference and every internal
    mass rides with its sphere, so this is conserved (Noether) for any commanded inputs.
    """
    dim = system.dim
    rows = _per_sample(system, sol, compiled(system).sphere_momenta)
    arr = np.array(rows, dtype=float).reshape(-1, 2, dim)
    return arr.sum(axis=1)


def sphere_momenta(system: ReferenceSystem, t: float, state: np.ndarray) -> np.ndarray:
    """Each sphere's generalized momentum ``dL/dp_i'`` at one state, shape ``(2, dim)``."""
    model = Equations(system)
    y = np.asarray(state, dtype=float).ravel()
    if y.size != 2 * model.nq:
        raise ValueError(f"state must have {2 * model.nq} entries, got {y.size}")
    X, V, S, SD, SDD = model.split(float(t), y)
    out = model.c.sphere_momenta(X, V, S, SD, SDD, model.P)
    return np.array(out, dtype=float).reshape(2, system.dim)
