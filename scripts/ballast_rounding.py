"""What a ballast is for, in floating point: the paper's `line` (shells of 1e-9) with and without
its ballasts, driven alike, and the largest difference in qpos after 1 s and 20 s.

In exact arithmetic the two runs are the same motion (the plugin adds the fluid inertia less the
ballast). Without a ballast MuJoCo divides the fluid's force by the shell's own mass, so
rounding grows by the ratio of added to shell mass (1e10 here); the figures of the README's
"The fluid declaration in MJCF" (and the reason for the plugin's light-shell warning).

    .venv/bin/python scripts/ballast_rounding.py
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np

import mjcf
from mjcf import builder

TIMES = (1.0, 20.0)


def line(ballast: bool) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(mjcf.path("line")))
    return (spec if ballast else builder.remove_ballasts(spec)).compile()


def positions(model: mujoco.MjModel) -> list[np.ndarray]:
    """qpos at TIMES under the controls (cos t, cos(t - 11 pi / 12))."""
    data, out = mujoco.MjData(model), []
    marks = [int(round(t / model.opt.timestep)) for t in TIMES]
    for k in range(1, marks[-1] + 1):
        data.ctrl[:] = np.cos(data.time), np.cos(data.time - 11 * np.pi / 12)
        mujoco.mj_step(model, data)
        if k in marks:
            out.append(data.qpos.copy())
    return out


def main() -> None:
    warnings.simplefilter("ignore", RuntimeWarning)  # the light-shell warning, expected here
    without, with_ = (positions(line(ballast)) for ballast in (False, True))
    for t, a, b in zip(TIMES, without, with_, strict=True):
        print(f"t = {t:g} s: max |qpos without - with ballasts| = {np.abs(a - b).max():.2e}")


if __name__ == "__main__":
    main()
