"""The paper's figures as named scenarios: MuJoCo rollout, reference, averaged model, Bode plots.

Each scenario function takes an output directory (and an optional progress callback and time
scale) and returns a :class:`ScenarioResult`: its metrics, each with the tolerance it must meet,
the figure it drew, and the JSON-ready samples for ``results/metrics.json``. Trajectory samples
are taken every 0.5 s from t = 0. Curves: MuJoCo solid, reference dashed, averaged dotted.

``horizon`` scales every scenario's simulated time (1.0 = the paper's horizons; the test suite
runs short horizons); tolerances do not change with it.
"""

from collections.abc import Callable

from comparisons.scenarios.bode import (
    BODE_DAMPING,
    BODE_EXCLUDE,
    BODE_W,
    bode_agreement,
    fig3,
    fig4,
    fig7,
)
from comparisons.scenarios.collision import collision_scenario
from comparisons.scenarios.exact import fig2_exact, fig10_exact
from comparisons.scenarios.exact_coefficients import exact_coefficients_scenario
from comparisons.scenarios.many_body import three_spheres_scenario
from comparisons.scenarios.mechanisms import limit_scenario, pendulum_scenario, rod_scenario
from comparisons.scenarios.result import Metric, Progress, ScenarioResult
from comparisons.scenarios.swimmer import swimmer3_scenario
from comparisons.scenarios.trajectories import (
    FIG5_SWITCH,
    fig2,
    fig5,
    fig5_inputs,
    fig8,
    fig8_inputs,
    fig10,
)
from comparisons.scenarios.trajectory_runs import (
    Trajectories,
    compared_until,
    max_position_error,
    position_metric,
    separation_error,
)
from comparisons.scenarios.wall import wall_scenario

SCENARIOS: dict[str, Callable[..., ScenarioResult]] = {
    "fig2": fig2,
    "fig3": fig3,
    "fig4": fig4,
    "fig5": fig5,
    "fig7": fig7,
    "fig8": fig8,
    "fig10": fig10,
    "swimmer3": swimmer3_scenario,
    "rod": rod_scenario,
    "collision": collision_scenario,
    "pendulum": pendulum_scenario,
    "limit": limit_scenario,
    "fig2_exact": fig2_exact,
    "fig10_exact": fig10_exact,
    "exact_coefficients": exact_coefficients_scenario,
    "three_spheres": three_spheres_scenario,
    "wall": wall_scenario,
}

__all__ = [
    "BODE_DAMPING",
    "BODE_EXCLUDE",
    "BODE_W",
    "FIG5_SWITCH",
    "SCENARIOS",
    "Metric",
    "Progress",
    "ScenarioResult",
    "Trajectories",
    "bode_agreement",
    "compared_until",
    "fig10",
    "fig2",
    "fig3",
    "fig4",
    "fig5",
    "fig5_inputs",
    "fig7",
    "fig8",
    "fig8_inputs",
    "max_position_error",
    "position_metric",
    "separation_error",
]
