"""Parameter sweeps: grids of MuJoCo rollouts with the fluid plugin, one number per grid point.

    python -m comparisons.sweeps --omega 2:4:41 --k 20:60:21 --T 30 --out sweeps/line_hold

Modules, in the direction data flows: :mod:`.grid` (scenarios, parameters, numerics, points),
:mod:`.measure` (the drift rate of the separation and the analytic band), :mod:`.chunk` (a chunk
of points rolled out together: the unit of work; :mod:`.segments`, one ``mujoco.rollout`` call
per segment of steps; :mod:`.faults` finds the points MuJoCo or the plugin stopped),
:mod:`.store` (``results.csv`` and the ``sweep.json`` that says which sweep a directory holds),
:mod:`.source` (scenario ``mjcf``: any model file, any joint types, driven through one commanded
joint), :mod:`.plots` (heatmaps), :mod:`.run` (resume, executors, Ctrl-C) and :mod:`.cli` (the
command line). The README's sweeps section gives the defaults' accuracy and speed.
"""

from comparisons.sweeps.chunk import clear_models, run_chunk
from comparisons.sweeps.cli import main
from comparisons.sweeps.grid import (
    LINE_HOLD_PARAMETERS,
    SCENARIOS,
    Numerics,
    line_hold_config,
    parse_axis,
    points,
)
from comparisons.sweeps.measure import drift_rate
from comparisons.sweeps.plots import heatmaps
from comparisons.sweeps.run import SweepInterrupted, SweepResult, run_sweep
from comparisons.sweeps.source import MJCF_PARAMETERS, ModelFile
from comparisons.sweeps.store import SweepLocked, SweepMismatch, load_rows

__all__ = [
    "LINE_HOLD_PARAMETERS",
    "MJCF_PARAMETERS",
    "ModelFile",
    "SCENARIOS",
    "Numerics",
    "SweepInterrupted",
    "SweepLocked",
    "SweepMismatch",
    "SweepResult",
    "clear_models",
    "drift_rate",
    "heatmaps",
    "line_hold_config",
    "load_rows",
    "main",
    "parse_axis",
    "points",
    "run_chunk",
    "run_sweep",
]
