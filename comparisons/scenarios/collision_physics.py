"""Scenario (b) of issue 10, the physics: the two spheres' model, the elastic map, the reference.

Two spheres (R = 2 and 1, rho = 1, shell masses 1, no internal masses) on x slides approach each
other from a distance and collide through MuJoCo contact: frictionless (condim 1) and undamped,
``solref = (-1e6, 0)`` on both geoms (MuJoCo's direct form: stiffness 1e6, damping 0). The
fluid's coefficients are held at contact while the spheres overlap (the plugin evaluates them
at max(d, R1 + R2)), so through the overlap the generalized inertia is the constant

    Mc = [[M_1, -N_x], [-N_x, M_2]] at d = R1 + R2 (Eq. 3):
    M_i = m_i + (2/3) pi rho R_i^3 (1 + 3 R1^3 R2^3 / d^6),  N_x = 2 pi rho R1^3 R2^3 / d^3,

the fluid's velocity-product force vanishes, and the contact force (a function of the overlap
alone, with no damping) is conservative. The contact is then exactly the impulsive elastic one
with the inertia Mc, along the contact normal n = (-1, 1) in velocity space:

    v+ = v- - 2 (n.v-) / (n.Mc^-1 n) Mc^-1 n,

with v- the velocities at first touch and v+ those at separation (both at d = R1 + R2). Before
and after, the fluid couples the spheres at a distance, so they are not free particles: the
velocities are compared where the contact starts and ends, and against the independent
reference (:mod:`comparisons.mechanism`, which has no contact) run through the approach to first
touch, mapped by the elastic formula, and run through the separation back to the starting gap.

The event-located MuJoCo run, the metrics, the figure and the report are in
:mod:`comparisons.scenarios.collision`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from comparisons.mechanism import Mechanism, accelerations
from comparisons.scenarios.mechanisms import SOLVER_TOLERANCE
from mjcf import builder
from mjcf.fluid import declare_fluid

RHO = 1.0
RADII = (2.0, 1.0)
SHELLS = (1.0, 1.0)
#: Contact stiffness of MuJoCo's direct solref (-stiffness, -damping): undamped.
STIFFNESS = 1.0e6
TIMESTEP = 1e-4
#: Initial velocities (toward each other) and the gap between the surfaces at horizon 1.
V0 = (1.0, -1.0)
GAP = 9.0
#: The contact normal n in velocity space (v1, v2).
NORMAL = np.array([-1.0, 1.0])


def contact_distance() -> float:
    return RADII[0] + RADII[1]


def collision_model(gap: float = GAP) -> mujoco.MjModel:
    """Sphere ``s1`` (R = 2) on slide ``x_s1`` and ``s2`` (R = 1) on ``x_s2``, centred about
    the origin `gap` apart (surface to surface); RK4 at TIMESTEP, undamped frictionless contact."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.tolerance = SOLVER_TOLERANCE
    declare_fluid(spec, RHO, "paper")
    d0 = contact_distance() + gap
    builder.add_fluid_sphere(spec, "s1", RADII[0], (-d0 / 2, 0.0), SHELLS[0], axes=("x",))
    builder.add_fluid_sphere(spec, "s2", RADII[1], (d0 / 2, 0.0), SHELLS[1], axes=("x",))
    for name in ("shell_s1", "shell_s2"):
        spec.geom(name).solref = [-STIFFNESS, 0.0]
    return spec.compile()


def contact_inertia() -> np.ndarray:
    """Mc, the generalized inertia of the two slides at d = R1 + R2, from Eq. 3 (written here,
    independently of the plugin's kernel)."""
    d, k = contact_distance(), (RADII[0] * RADII[1]) ** 3
    M = np.array(SHELLS) + 2.0 / 3.0 * math.pi * RHO * np.array(RADII) ** 3 * (1 + 3 * k / d**6)
    N = 2.0 * math.pi * RHO * k / d**3
    return np.array([[M[0], -N], [-N, M[1]]])


def elastic(v_before: np.ndarray, inertia: np.ndarray | None = None) -> np.ndarray:
    """The impulsive elastic solution v+ = v- - 2 (n.v-)/(n.Mc^-1 n) Mc^-1 n."""
    Mc = contact_inertia() if inertia is None else inertia
    w = np.linalg.solve(Mc, NORMAL)
    return np.asarray(v_before) - 2.0 * (NORMAL @ v_before) / (NORMAL @ w) * w



@dataclass
class ReferenceCollision:
    """The reference through the approach (to first touch) and the separation (from touch,
    with the elastic v+, back to the starting distance); dense solutions of each."""

    touch: tuple[float, np.ndarray, np.ndarray]
    back: tuple[float, np.ndarray, np.ndarray]
    approach: object
    separation: object


def reference_collision(model: mujoco.MjModel) -> ReferenceCollision:
    """The independent reference (:mod:`comparisons.mechanism`, DOP853 at rtol 1e-10) of the
    contact-free motion before and after the collision, joined by :func:`elastic`."""
    mech = Mechanism.from_model(model)
    q0 = np.array([model.qpos0[0], model.qpos0[1]])
    d0 = float(q0[1] - q0[0])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[2:], accelerations(mech, t, y[:2], y[2:])])

    def run(y0, t0, distance, direction):
        def event(t, y):
            return y[1] - y[0] - distance

        event.terminal, event.direction = True, direction
        sol = solve_ivp(rhs, (t0, t0 + 100.0), y0, method="DOP853", rtol=1e-10, atol=1e-12,
                        events=event, dense_output=True)  # fmt: skip
        if sol.status != 1:
            raise RuntimeError(f"reference collision: no event reached ({sol.message})")
        return sol, (float(sol.t_events[0][0]), sol.y_events[0][0][:2], sol.y_events[0][0][2:])

    approach, touch = run(np.concatenate([q0, V0]), 0.0, contact_distance(), -1)
    y_sep = np.concatenate([touch[1], elastic(touch[2])])
    separation, back = run(y_sep, touch[0], d0, 1)
    return ReferenceCollision(touch, back, approach.sol, separation.sol)
