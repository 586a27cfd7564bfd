"""Numerical evaluation of the reference's equations and its zero-momentum initial state."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from comparisons.reference.derivation import compiled, params
from comparisons.reference.system import ReferenceSystem, finite


class Equations:
    """Numerical evaluation of one system's equations (state layout: package docstring)."""

    def __init__(self, system: ReferenceSystem) -> None:
        self.system = system
        self.c = compiled(system)
        self.P = params(system)
        self.dim = system.dim
        self.npos = 2 * self.dim
        self.nq = self.npos + len(self.c.compliant)
        self.inputs = [sph.mass.input for sph in system.spheres]
        self.contact = float(system.spheres[0].R + system.spheres[1].R)

    def split(self, t: float, y: np.ndarray, rates: Sequence[float] | None = None):
        """(X, V, S, SD, SDD) lists from a state; commanded entries from the inputs at t."""
        npos, nq = self.npos, self.nq
        X = [float(v) for v in y[:npos]]
        V = [float(v) for v in y[nq : nq + npos]]
        S = [0.0, 0.0]
        SD = [0.0, 0.0]
        SDD = [0.0, 0.0]
        for i, inp in enumerate(self.inputs):
            if inp is not None:
                S[i] = inp.value(t)
                SD[i] = inp.rate(t) if rates is None else rates[i]
                SDD[i] = inp.accel(t)
        for j, i in enumerate(self.c.compliant):
            S[i] = float(y[npos + j])
            SD[i] = float(y[nq + npos + j])
        return X, V, S, SD, SDD

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(y)):
            raise ValueError(f"non-finite state during integration at t = {float(t)!r}")
        X, V, S, SD, SDD = self.split(t, y)
        mflat, f = self.c.mass_and_force(X, V, S, SD, SDD, self.P)
        nq = self.nq
        acc = np.linalg.solve(np.array(mflat, dtype=float).reshape(nq, nq), np.array(f))
        if not np.all(np.isfinite(acc)):
            raise ValueError(f"non-finite acceleration during integration at t = {float(t)!r}")
        out = np.empty(2 * nq)
        out[:nq] = y[nq:]
        out[nq:] = acc
        return out

    def mass_matrix(self, t: float, y: np.ndarray) -> np.ndarray:
        X, V, S, SD, SDD = self.split(t, y)
        mflat, _ = self.c.mass_and_force(X, V, S, SD, SDD, self.P)
        return np.array(mflat, dtype=float).reshape(self.nq, self.nq)

    def offset(self, t: float, y: np.ndarray, rates: Sequence[float] | None = None) -> np.ndarray:
        X, V, S, SD, SDD = self.split(t, y, rates)
        return np.array(self.c.gen_momentum_offset(X, V, S, SD, SDD, self.P), dtype=float)

    def separation(self, y: np.ndarray) -> float:
        X = [float(v) for v in y[: self.npos]]
        return float(self.c.separation(X, X, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], self.P))


def _check_p0(system: ReferenceSystem, p0) -> np.ndarray:
    dim = system.dim
    if p0 is None:
        p0 = [[-4.0], [4.0]] if dim == 1 else [[-4.0, -4.0], [4.0, 4.0]]
    try:
        arr = np.asarray(p0, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"p0 must be numeric with 2*{dim} entries, got {p0!r}") from exc
    if arr.size != 2 * dim:
        raise ValueError(
            f"p0 must hold two sphere centres of dimension {dim} ({2 * dim} numbers), "
            f"got shape {arr.shape}"
        )
    arr = arr.reshape(2, dim)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"p0 must be finite, got {p0!r}")
    return arr


def check_overlap(model: Equations, y: np.ndarray, what: str) -> None:
    d = model.separation(y)
    if not d > model.contact:
        raise ValueError(
            f"{what}: spheres overlap or touch (separation d = {d!r} <= R1 + R2 = "
            f"{model.contact!r})"
        )


def initial_state(
    system: ReferenceSystem,
    p0=None,
    t0: float = 0.0,
    *,
    compliant_s0: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """The ODE state at ``t0`` (layout in the package docstring).

    Sphere centres at ``p0`` (default ``x = (-4, 4)`` on the line, ``(-4, -4), (4, 4)`` in the
    plane); commanded masses at their input's value moving at its rate (not state); compliant
    masses at rest at ``compliant_s0`` (default 0; entries of commanded spheres must be 0).
    The sphere velocities make each sphere's generalized momentum ``dL/dp_i'`` vanish, a linear
    solve with the velocity block of the kinetic-energy Hessian (Eqs. 3/12 + 5/15).
    """
    t0 = finite(t0, "t0")
    model = Equations(system)
    pos = _check_p0(system, p0)
    if len(compliant_s0) != 2:
        raise ValueError(f"compliant_s0 must have two entries, got {compliant_s0!r}")
    for i, val in enumerate(compliant_s0):
        finite(val, f"compliant_s0[{i}]")
        if system.spheres[i].mass.commanded and val != 0.0:
            raise ValueError(
                f"compliant_s0[{i}] must be 0 because sphere {i + 1}'s mass is commanded "
                f"(its displacement comes from its input), got {val!r}"
            )
    nq, npos = model.nq, model.npos
    y = np.zeros(2 * nq)
    y[:npos] = pos.ravel()
    for j, i in enumerate(model.c.compliant):
        y[npos + j] = float(compliant_s0[i])
    check_overlap(model, y, "initial state")
    # dL/dq' = M q' + offset; solve the sphere rows for the sphere velocities with the
    # compliant velocities at zero.
    mass = model.mass_matrix(t0, y)
    off = model.offset(t0, y)
    y[nq : nq + npos] = np.linalg.solve(mass[:npos, :npos], -off[:npos])
    return y
