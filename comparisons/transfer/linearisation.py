"""``H`` of the MJCF model with the fluid plugin, from MuJoCo's linearisation.

MuJoCo's Euler is semi-implicit: ``v+ = v + h a(q, v, u)``, then ``q+ = q + h v+``. The velocity
rows of its one-step Jacobian are therefore exactly ``[h da/dq, I + h da/dv, h da/du]`` (the
model is linearised with implicit joint damping switched off, ``mjDSBL_EULERDAMP``, which would
otherwise replace ``M`` by ``M + h D``; the plugin follows that flag). This gives the continuous
Jacobians MuJoCo evaluates, to finite-difference accuracy, and is what :func:`mujoco_transfer`
uses. ``logm(A_d) / h`` instead returns the generator whose exact flow *is* Euler's map: it differs
from the physics by O(h w), negligible for the 1-10 rad/s dynamics but not for the commanded-mass
servo (``w_servo h = 0.25`` at its default 500 rad/s and h = 5e-4): the position/velocity
mixing it introduces in the servo modes leaks into the velocity states and leaves errors of
several per cent in ``|H|``.
:func:`mujoco_frequency_response` offers it for comparison, with the discrete response at
``z = exp(j w h)`` (``O(h)``; ``tests/test_transfer.py`` measures both).
An RK4 configuration is linearised with Euler, which yields the same continuous Jacobians.

The one-step Jacobians are central differences of full ``mj_step`` calls, not
``mujoco.mjd_transitionFD``: that skips the position and velocity stages when it perturbs the
controls, and the fluid's force, computed in the passive stage, depends on the controls (it is the
exact coupled acceleration), so its ``B`` misses the fluid coupling (the passive sphere's entries
are zero); the engine plugin also refuses a step whose passive stage was skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np
import scipy.linalg
from scipy import signal

import hydro_plugin
from comparisons.transfer.reduction import eliminate
from comparisons.transfer.roles import Roles, roles, with_damping
from mjcf import builder
from mjcf.builder import SystemConfig, mass_joint_name


@dataclass
class MujocoLinearisation:
    """Discrete one-step Jacobians of the MJCF model (with the fluid plugin) at the rest state.

    ``A`` (2 nv x 2 nv) and ``B`` (2 nv x nu) in MuJoCo's layout ``(dq, qvel)``, central
    differences of full ``mj_step`` calls (module docstring).
    ``joints``: joint names by dof (all joints are slides). ``timestep``: ``h``.
    """

    A: np.ndarray
    B: np.ndarray
    timestep: float
    joints: tuple[str, ...]
    roles: Roles
    mass_joint: str

    @property
    def nv(self) -> int:
        return len(self.joints)

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``K = da/dq, C = da/dv, g = da/dctrl`` from Euler's velocity update (exact for it)."""
        nv, h = self.nv, self.timestep
        K = self.A[nv:, :nv] / h
        C = (self.A[nv:, nv:] - np.eye(nv)) / h
        g = self.B[nv:, 0] / h
        return K, C, g

    def indices(self) -> tuple[int, int, int]:
        """Dofs: the driven and the passive sphere (along the mass axis), the compliant mass."""
        r = self.roles
        return (
            self.joints.index(f"{r.axis}{r.driven + 1}"),
            self.joints.index(f"{r.axis}{r.passive + 1}"),
            self.joints.index(self.mass_joint),
        )


def mujoco_linearisation(
    config: SystemConfig, damping: float | None = None, eps: float = 1e-6
) -> MujocoLinearisation:
    """Linearise the compiled MJCF model of `config` (the fluid is its engine plugin).

    About qpos0 (spheres at their configured positions, masses at 0), qvel = 0, ctrl = 0. Euler
    with implicit joint damping disabled (module docstring); an RK4 config is linearised with
    Euler (the continuous Jacobians are the same). `eps`: the finite-difference step.
    """
    config = with_damping(config, damping)
    r = roles(config)
    if config.integrator != "euler":
        config = replace(config, integrator="euler")
    model = builder.build_model(config)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    if model.nu != 1:
        raise ValueError(f"{config.name}: expected one servo, got {model.nu}")
    for j in range(model.njnt):
        if int(model.jnt_type[j]) != mujoco.mjtJoint.mjJNT_SLIDE:
            raise ValueError(f"{config.name}: expected slide joints only")
    joints = tuple(model.joint(j).name for j in range(model.njnt))
    A, B = _step_jacobians(model, eps)
    return MujocoLinearisation(
        A=A,
        B=B,
        timestep=float(model.opt.timestep),
        joints=joints,
        roles=r,
        mass_joint=mass_joint_name(config, r.passive),
    )


def _step_jacobians(model: mujoco.MjModel, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and ``B`` of one ``mj_step`` from rest at ``qpos0`` (``ctrl = 0``), central
    differences of step `eps` in each position (``mj_integratePos``), velocity and control."""
    hydro_plugin.check(model)  # the fluid is the model's engine plugin: check its declaration
    nv, nu = model.nv, model.nu
    q0 = model.qpos0.copy()

    def step(column: int, sign: float) -> np.ndarray:
        data = mujoco.MjData(model)
        if column < nv:
            dq = np.zeros(nv)
            dq[column] = sign * eps
            mujoco.mj_integratePos(model, data.qpos, dq, 1.0)
        elif column < 2 * nv:
            data.qvel[column - nv] = sign * eps
        else:
            data.ctrl[column - 2 * nv] = sign * eps
        mujoco.mj_step(model, data)
        dq_end = np.zeros(nv)
        mujoco.mj_differentiatePos(model, dq_end, 1.0, q0, data.qpos)
        return np.concatenate([dq_end, data.qvel])

    J = np.column_stack([(step(c, 1.0) - step(c, -1.0)) / (2.0 * eps) for c in range(2 * nv + nu)])
    return J[:, : 2 * nv], J[:, 2 * nv :]


def mujoco_transfer(
    config: SystemConfig, damping: float | None = None, eps: float = 1e-6
) -> signal.TransferFunction:
    """``H(s) = X2'(s) / X1'(s)`` of the MJCF model with the fluid plugin (cf. Figs. 3, 4, 7).

    Linearised by :func:`mujoco_linearisation` (``mjd_transitionFD``, step `eps`), converted to
    continuous time through Euler's velocity update and reduced with the servo in the loop by
    eliminating the control (:mod:`.reduction`): the result is the ratio of the ctrl -> x2' and
    ctrl -> x1' transfer functions, in which the servo dynamics cancel. `damping` overrides the
    compliant mass's joint damping.
    """
    lin = mujoco_linearisation(config, damping, eps)
    K, C, g = lin.continuous()
    return eliminate(K, C, g, *lin.indices(), f"{config.name} (MuJoCo)")


def mujoco_frequency_response(
    config: SystemConfig,
    w: np.ndarray,
    damping: float | None = None,
    eps: float = 1e-6,
    conversion: str = "euler",
) -> np.ndarray:
    """``G_{x2' <- ctrl}(jw) / G_{x1' <- ctrl}(jw)`` from the full linearised MuJoCo model.

    The brute-force counterpart of :func:`mujoco_transfer` (no reduction), for cross-checks.
    `conversion`: ``"euler"`` (continuous Jacobians from Euler's update, as mujoco_transfer),
    ``"logm"`` (``logm`` of the augmented ``[[A, B], [0, 1]]`` divided by ``h``: zero-order-hold
    inverse), or ``"discrete"`` (the discrete system at ``z = exp(j w h)``).
    """
    lin = mujoco_linearisation(config, damping, eps)
    nv, h = lin.nv, lin.timestep
    nx = 2 * nv
    i_a, i_b, _ = lin.indices()
    w = np.asarray(w, dtype=float)
    if conversion == "euler":
        K, C, g = lin.continuous()
        Ac = np.block([[np.zeros((nv, nv)), np.eye(nv)], [K, C]])
        Bc = np.concatenate([np.zeros(nv), g])
        points, Am, Bm = 1j * w, Ac, Bc
    elif conversion == "logm":
        aug = np.zeros((nx + 1, nx + 1))
        aug[:nx, :nx] = lin.A
        aug[:nx, nx] = lin.B[:, 0]
        aug[nx, nx] = 1.0
        L = scipy.linalg.logm(aug).real / h
        points, Am, Bm = 1j * w, L[:nx, :nx], L[:nx, nx]
    elif conversion == "discrete":
        points, Am, Bm = np.exp(1j * w * h), lin.A, lin.B[:, 0]
    else:
        raise ValueError(f"conversion must be 'euler', 'logm' or 'discrete', got {conversion!r}")
    eye = np.eye(nx)
    X = np.array([np.linalg.solve(p * eye - Am, Bm) for p in points])
    return X[:, nv + i_b] / X[:, nv + i_a]
