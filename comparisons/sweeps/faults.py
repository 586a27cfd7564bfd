"""How a failure is found in a ``mujoco.rollout`` result (:mod:`.chunk` flags such points).

Every state value must be finite (a fluid plugin failure in a rollout thread sets the state to
NaN) and the time column must advance by exactly ``h`` at every step (when MuJoCo warns about a
bad qpos/qvel/qacc/ctrl it resets the data, so time returns to 0 and qpos to qpos0, and
``mujoco.rollout`` stops stepping that trajectory after any warning and repeats its state: time
stands still). :func:`faulty` screens a whole chunk's states at once; :func:`trajectory_fault`
says why, for the suspects alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def trajectory_fault(traj: np.ndarray, t0: float, h: float, first: int = 0) -> str | None:
    """Why a ``mujoco.rollout`` trajectory (rows ``(time, qpos, qvel, ...)`` after each step, from
    time `t0` at step `h`) is not physics, or None. `first`: the steps before `traj`'s first
    row (a later segment of a longer run), so that the step the message names is the run's.

    Non-finite values anywhere: the fluid plugin failed in a rollout thread (it sets the state to
    NaN). The time column not advancing by exactly `h` at some step: MuJoCo warned and reset the
    data (time back to 0) or ``mujoco.rollout`` stopped stepping after a warning (time frozen).
    """
    finite = np.isfinite(traj).all(axis=1)
    if not finite.all():
        j = int(np.flatnonzero(~finite)[0])
        return f"the state became non-finite at step {first + j + 1} (t = {t0 + (j + 1) * h:.6g})"
    time = traj[:, 0]
    dt = np.diff(np.concatenate(([t0], time)))
    off = np.abs(dt - h) > 1e-6 * h + 4.0 * np.spacing(np.abs(time))
    if not off.any():
        return None
    j = int(np.flatnonzero(off)[0])
    t, step = t0 + j * h, first + j + 1
    if dt[j] < 0 or time[j] == 0.0:
        return f"MuJoCo reset the data at step {step} (t = {t:.6g}) after a warning"
    if dt[j] == 0:
        return f"MuJoCo stopped stepping at step {step} (t = {t:.6g}) after a warning"
    return f"time advanced by {dt[j]!r} instead of h = {h!r} at step {step} (t = {t:.6g})"


def faulty(states: np.ndarray, t0: Sequence[float], h: float) -> np.ndarray:
    """Which trajectories of one ``mujoco.rollout`` result (``states[i]``, from time ``t0[i]``)
    may hold a fault that :func:`trajectory_fault` names: its tests on the whole array at once
    (a few array operations per chunk instead of a dozen per point), with the time tolerance
    ``1e-6 h`` only, below its own (which adds a few ulp of the time), so that no fault is missed;
    :func:`trajectory_fault` then decides for these alone."""
    finite = np.isfinite(states).all(axis=(1, 2))
    dt = np.diff(states[:, :, 0], axis=1, prepend=np.asarray(t0, dtype=float)[:, None])
    return ~finite | (np.abs(dt - h) > 1e-6 * h).any(axis=1)
