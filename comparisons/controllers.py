"""A frequency-switching controller of the separation for the ``line-hold`` task (Fig. 5 idea).

Only xi1 is commanded; xi2 rides on its spring. A sinusoidal xi1 = A sin(phi), phi' = w, makes
the spheres attract or repel on average depending on w (the paper's Sec. II.C, Fig. 5): the
passive sphere's velocity is x2' = H(i w) x1' with H the transfer function of the linearised
Euler-Lagrange equations of Eq. 7, and the period-averaged force on the separation has the sign of
Re H (Eq. 4: repulsion when x1' and x2' are less than a quarter period apart).

Transfer-function analysis (done once, before the runs)
-------------------------------------------------------
* The linearisation about rest at separation d (velocities zero, so the d-dependence of M_i and
  N_x drops out of the linear terms) in the unknowns (x1, x2, xi2) driven by xi1 = e^{i w t}::

      (M1 + mu1) x1'' - N x2''              = -mu1 xi1''
      -N x1'' + (M2 + mu2) x2'' + mu2 xi2'' = 0
      mu2 (x2'' + xi2'') + c xi2' + k xi2   = 0

  with M_i = m_i + (2/3) pi rho R_i^3 (1 + 3 R1^3 R2^3 / d^6) and N = 2 pi rho R1^3 R2^3 / d^3
  (Eq. 3), solved at each w; H = X2 / X1. The attraction band (Re H < 0) is taken from
  ``comparisons.transfer.attraction_band`` when that module imports, else from a scan of this
  linearisation; the report prints the source and both bands (undamped they agree:
  (sqrt(k/mu2), w_p) = (3.000, 3.418) rad/s at d = 8 for mu2 = 5, k = 45).
* The mean separating force per unit amplitude^2 is the second-order average of dT/dd with the
  linear velocities V_i = i w X_i: ``F(w, d) = 1/2 [1/2 M1'(d) |V1|^2 + (3 N / d) Re(V1 conj V2)
  + 1/2 M2'(d) |V2|^2]``. The middle term is the paper's Eq. 4; the self terms (the d-dependence of
  M_i) always attract and are kept: with mu1 = 20 they cancel most of Eq. 4's repulsion below the
  band (at the paper's 2 rad/s the net repulsion is about half of Eq. 4's).
* The attracting frequency ``w_a`` is the one inside the band with the most negative worst-case F
  over d in [target - 1, target + 1], among frequencies whose predicted xi2 amplitude at full
  amplitude stays under a quarter of its joint limit (0.425 of 1.7, room for transients); the
  repelling ``w_r`` is, among the frequencies outside the band (w <= 4.5 rad/s, same xi2 limit)
  that repel at least half as strongly as w_a attracts, the one farthest from the pole w_p (the
  compliant mass's resonance), so that a free oscillation of xi2 beats quickly against it. For the
  Fig. 5 parameters this gives 3.205 and 4.5 rad/s (the paper: 3.2 and 2).

Closed loop (every control step, 0.01 s)
----------------------------------------
* Slow separation: each sphere's isolated momentum centre cancels the fast kinematic oscillation
  of Eq. 6, ``D = (x2 + a2 xi2) - (x1 + a1 xi1)``, ``a_i = mu_i / (mu_i + M_i)``, and its rate
  likewise; both go through a first-order low-pass (tau = 2 s).
* Switching: a PD law on e = D - target asks for a mean force ``u = -(Kp e + Kd D')``; u < 0
  selects ``w_a``, u > 0 ``w_r``. The amplitude follows ``min(A_max, sqrt(|u| / |F(w, D)|))`` (the
  predicted mean force then equals u until it saturates) at a limited rate (A_max in 10 s); a
  switch first ramps A to 0 and changes the frequency there, with continuous phase. Kp puts the
  linear region at |e| <= 0.25, Kd gives the slow loop a damping ratio of 0.8 for the reduced
  inertia of the separation.
* xi2 free-mode damping: the spring is undamped and the fluid dissipates nothing, so every change
  of the forcing leaves a free oscillation of xi2 at w_p that never decays; beating against w_a
  (0.2 rad/s apart, a 30 s beat) it makes the mean force wander in sign and the pure switching
  loop drift (the report's G = 0 table). The controller therefore adds to xi1 a small term at
  the mode: ``-G sign(r) xi2'_free / w_p`` (capped at 0.2), where ``xi2'_free`` is the measured
  xi2 rate minus the linearisation's forced response to the sinusoid and ``xi2'' + w_p^2 xi2 =
  r xi1`` is the mode's coupling to xi1 near the pole (from the same linearisation); this damps
  the mode at about ``|r| G / (2 w_p)`` per second and, being in quadrature with the mode, adds
  no mean force. ``mode_gain=0`` is the pure frequency-switching controller.
* The command is the servo target (no velocity feed-forward: the servo's lag, 2 / servo_omega =
  4 ms at the default 500 rad/s, is negligible at 3-4.5 rad/s).

:func:`episode` runs one closed-loop episode of the task and measures it;
``scripts/line_hold_controller.py`` runs the starts and writes the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydro_plugin import envs
from hydro_plugin.kernel import N_x, added_mass, effective_mass, longitudinal_excess
from mjcf import builder


# ------------------------------------------------------------------ linearisation
def linear_response(config: builder.SystemConfig, d: float, w: np.ndarray) -> np.ndarray:
    """Complex amplitudes (X1, X2, Xi2) per unit xi1 amplitude at frequencies `w`, (len(w), 3)."""
    s1, s2 = config.spheres
    rho, R1, R2 = config.rho, s1.R, s2.R
    M1 = effective_mass(rho, R1, R1, R2, d, s1.m)
    M2 = effective_mass(rho, R2, R1, R2, d, s2.m)
    mu1, mu2, k, c = s1.mass.mu, s2.mass.mu, s2.mass.k, s2.mass.damping
    N = N_x(rho, R1, R2, d)
    out = np.empty((len(np.atleast_1d(w)), 3), dtype=complex)
    for n, ww in enumerate(np.atleast_1d(w)):
        s2_ = -(ww**2)
        A = np.array(
            [
                [(M1 + mu1) * s2_, -N * s2_, 0.0],
                [-N * s2_, (M2 + mu2) * s2_, mu2 * s2_],
                [0.0, mu2 * s2_, mu2 * s2_ + 1j * ww * c + k],
            ],
            dtype=complex,
        )
        out[n] = np.linalg.solve(A, np.array([-mu1 * s2_, 0.0, 0.0], dtype=complex))
    return out


def transfer(config: builder.SystemConfig, d: float, w: np.ndarray) -> np.ndarray:
    """H(i w) = x2' / x1' of the linearisation."""
    X = linear_response(config, d, w)
    return X[:, 1] / X[:, 0]


def mean_force(config: builder.SystemConfig, d: float, w: np.ndarray) -> np.ndarray:
    """Period-averaged separating force per unit xi1 amplitude^2 (> 0 repels), (len(w),)."""
    s1, s2 = config.spheres
    rho, R1, R2 = config.rho, s1.R, s2.R
    X = linear_response(config, d, w)
    V1, V2 = 1j * np.asarray(w) * X[:, 0], 1j * np.asarray(w) * X[:, 1]
    N = N_x(rho, R1, R2, d)
    dM = [-6.0 / d * longitudinal_excess(rho, R, R1, R2, d) for R in (R1, R2)]  # dM_i/dd
    return 0.5 * (
        0.5 * dM[0] * np.abs(V1) ** 2
        + 3.0 * N / d * np.real(V1 * np.conj(V2))
        + 0.5 * dM[1] * np.abs(V2) ** 2
    )


def own_attraction_band(config: builder.SystemConfig, d: float) -> tuple[float, float]:
    """Frequency interval where Re H < 0 (Eq. 4 attracts), from a fine scan of the linearisation."""
    w = np.arange(0.05, 10.0, 1e-4)
    attract = np.real(transfer(config, d, w)) < 0
    if not attract.any():
        raise RuntimeError("the linearisation has no attracting frequency below 10 rad/s")
    idx = np.flatnonzero(attract)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    best = max(runs, key=len)
    return float(w[best[0]]), float(w[best[-1]])


def attraction_band(config: builder.SystemConfig, d: float) -> tuple[tuple[float, float], str]:
    """The band and where it came from (comparisons.transfer when available, else our own)."""
    own = own_attraction_band(config, d)
    try:
        from comparisons import transfer as project_transfer  # noqa: PLC0415

        band = project_transfer.attraction_band(config, damping=config.spheres[1].mass.damping)
        lo, hi = (float(v) for v in band)
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"unexpected band {band!r}")
        return (lo, hi), f"comparisons.transfer.attraction_band (own linearisation: {own})"
    except Exception as exc:  # noqa: BLE001 (absent, still being written, or another API)
        return own, f"own linearisation (comparisons.transfer unavailable: {exc!r})"


@dataclass
class Design:
    band: tuple[float, float]
    band_source: str
    w_attract: float
    w_repel: float
    f_attract: float  # worst-case mean force per unit amplitude^2 over d in [target +- 1]
    f_repel: float
    xi2_attract: float  # predicted xi2 amplitude per unit xi1 amplitude
    xi2_repel: float


def design(
    config: builder.SystemConfig,
    target: float,
    amplitude: float,
    xi2_reach: float,
    w_max: float = 4.5,
    xi2_fraction: float = 0.25,
) -> Design:
    """Choose the attracting and repelling frequencies (see the module docstring)."""
    band, source = attraction_band(config, target)
    ds = np.array([target - 1.0, target, target + 1.0])
    w = np.arange(0.5, w_max + 1e-9, 0.005)
    forces = np.array([mean_force(config, d, w) for d in ds])  # (nd, nw)
    xi2 = np.array([np.abs(linear_response(config, d, w)[:, 2]) for d in ds]).max(axis=0)
    xi2_ok = xi2 * amplitude <= xi2_fraction * xi2_reach
    inside = (w > band[0]) & (w < band[1])
    worst_attract = forces.max(axis=0)  # least attracting over d
    worst_repel = forces.min(axis=0)  # least repelling over d
    cand = inside & xi2_ok & (worst_attract < 0)
    if not cand.any():
        raise RuntimeError(f"no robustly attracting frequency in the band {band}")
    ia = int(np.flatnonzero(cand)[np.argmin(worst_attract[cand])])
    # Repel: at least half as strong as the attraction, and as far from the band's pole (the
    # compliant mass's resonance) as possible, so that its free oscillation beats fast.
    cand_r = ~inside & xi2_ok & (worst_repel >= -0.5 * worst_attract[ia])
    if not cand_r.any():
        cand_r = ~inside & xi2_ok & (worst_repel > 0)
    if not cand_r.any():
        raise RuntimeError("no robustly repelling frequency outside the band")
    ir = int(np.flatnonzero(cand_r)[np.argmax(np.abs(w[cand_r] - band[1]))])
    return Design(
        band=band,
        band_source=source,
        w_attract=float(w[ia]),
        w_repel=float(w[ir]),
        f_attract=float(worst_attract[ia]),
        f_repel=float(worst_repel[ir]),
        xi2_attract=float(xi2[ia]),
        xi2_repel=float(xi2[ir]),
    )


# ------------------------------------------------------------------ the controller
class SwitchingController:
    """Frequency-switching PD controller of the slow separation (see the module docstring)."""

    def __init__(
        self,
        config: builder.SystemConfig,
        plan: Design,
        target: float,
        amplitude: float,
        mode_gain: float = 2.0,
        mode_cap: float = 0.2,
    ) -> None:
        self.config, self.plan, self.target, self.amplitude = config, plan, target, amplitude
        s1, s2 = config.spheres
        M = [s.m + added_mass(config.rho, s.R) for s in (s1, s2)]
        self.a = [s.mass.mu / (s.mass.mu + Mi) for s, Mi in zip((s1, s2), M, strict=True)]
        inertia = [Mi + s.mass.mu for s, Mi in zip((s1, s2), M, strict=True)]
        reduced = inertia[0] * inertia[1] / (inertia[0] + inertia[1])
        f_sat = min(-plan.f_attract, plan.f_repel) * amplitude**2
        self.kp = f_sat / 0.25  # linear (unsaturated) for |e| <= 0.25
        self.kd = 2.0 * 0.8 * math.sqrt(self.kp * reduced)  # damping ratio 0.8 of the slow loop
        self.tau = 2.0
        self.slew = amplitude / 10.0  # |dA/dt|: full amplitude in 10 s (adiabatic for xi2)
        self.hysteresis = 0.02 * f_sat
        self.A = 0.0
        self.phase = 0.0
        self.D = self.V = None
        self.omega = plan.w_attract
        # Damping of the compliant mass's free oscillation (see the module docstring): its
        # frequency is the transfer function's pole w_p, and near it the linearisation gives
        # xi2 ~ r xi1 / (w_p^2 - w^2), i.e. xi2'' + w_p^2 xi2 = r xi1 for the free mode.
        M2 = effective_mass(config.rho, s2.R, s1.R, s2.R, target, s2.m)
        k, mu2 = s2.mass.k, s2.mass.mu
        self.w_p = math.sqrt(k * (M2 + mu2) / (M2 * mu2))
        w_near = self.w_p * (1 - 1e-4)
        R_near = linear_response(config, target, np.array([w_near]))[0, 2]
        self.r = float(np.real(R_near)) * (self.w_p**2 - w_near**2)
        self.mode_gain, self.mode_cap = mode_gain, mode_cap
        self.mode_damping_rate = abs(self.r) * mode_gain / (2 * self.w_p)  # 1/s, linear

    def slow_state(self, obs: dict) -> tuple[float, float]:
        x, v = obs["sphere_positions"], obs["sphere_velocities"]
        xi, xiv = obs["mass_positions"], obs["mass_velocities"]
        D = (x[1] + self.a[1] * xi[1]) - (x[0] + self.a[0] * xi[0])
        V = (v[1] + self.a[1] * xiv[1]) - (v[0] + self.a[0] * xiv[0])
        return float(D), float(V)

    def __call__(self, obs: dict, dt: float) -> np.ndarray:
        D, V = self.slow_state(obs)
        if self.D is None:
            self.D, self.V = D, V
        alpha = dt / self.tau
        self.D += alpha * (D - self.D)
        self.V += alpha * (V - self.V)
        e = self.D - self.target
        u = -(self.kp * e + self.kd * self.V)
        wanted = self.plan.w_repel if u > 0 else self.plan.w_attract
        if wanted != self.omega and abs(u) > self.hysteresis:
            a_target = 0.0  # ramp down first; switch the frequency at zero amplitude
            if self.A <= 1e-9:
                self.omega = wanted
        elif wanted != self.omega:
            a_target = 0.0
        else:
            gain = abs(float(mean_force(self.config, self.D, np.array([self.omega]))[0]))
            a_target = min(self.amplitude, math.sqrt(abs(u) / gain)) if gain > 0 else 0.0
        step = self.slew * dt
        xi1_mode = self.mode_command(obs)
        self.A = min(max(a_target, self.A - step), self.A + step)
        self.phase += self.omega * dt
        return np.array([self.A * math.sin(self.phase) + xi1_mode])

    def mode_command(self, obs: dict) -> float:
        """xi1 term that damps xi2's free oscillation: -G sign(r) xi2'_free / w_p, capped."""
        if self.mode_gain == 0:
            return 0.0
        R_w = linear_response(self.config, self.D, np.array([self.omega]))[0, 2]
        z = self.A * np.exp(1j * (self.phase - 0.5 * math.pi))  # xi1 = Re(z) = A sin(phase)
        xi2_rate_forced = float(np.real(R_w * 1j * self.omega * z))
        free_rate = float(obs["mass_velocities"][1]) - xi2_rate_forced
        u = -self.mode_gain * math.copysign(1.0, self.r) * free_rate / self.w_p
        return float(np.clip(u, -self.mode_cap, self.mode_cap))


# ------------------------------------------------------------------ experiment
def episode(
    d0: float,
    task_kwargs: dict,
    plan: Design,
    *,
    target: float,
    amplitude: float,
    duration: float,
    tol: float,
    mode_gain: float,
) -> dict:
    """One closed-loop episode of line-hold from separation `d0`; returns the measurements.

    `task_kwargs` are the line_compliant parameters (mu, k, damping); `tol` is the settling band
    on the trailing 5 s mean of the separation.
    """
    env = envs.load(
        "line-hold",
        task_kwargs={"initial_separation": d0, "noise": 0.0, "target": target, **task_kwargs},
        environment_kwargs={"time_limit": duration},
    )
    try:
        config = builder.line_compliant(**task_kwargs)
        ctrl = SwitchingController(config, plan, target, amplitude, mode_gain=mode_gain)
        dt = env.control_timestep()
        ts = env.reset()
        seps, rewards, xi2 = [], [], []
        switches, omega = 0, ctrl.omega
        contact = False
        while not ts.last():
            action = ctrl(ts.observation, dt)
            switches += ctrl.omega != omega
            omega = ctrl.omega
            ts = env.step(action)
            seps.append(ts.observation["separation"][0])
            rewards.append(ts.reward)
            xi2.append(abs(ts.observation["mass_positions"][1]))
            contact = contact or ts.discount == 0.0
        seps = np.array(seps)
        t = dt * np.arange(1, len(seps) + 1)
        # Trailing 5 s moving average of the separation: removes the fast oscillation.
        window = int(round(5.0 / dt))
        csum = np.concatenate([[0.0], np.cumsum(seps)])
        n = np.arange(1, len(seps) + 1)
        lo = np.maximum(n - window, 0)
        mean_sep = (csum[n] - csum[lo]) / (n - lo)
        err = mean_sep - target
        outside = np.flatnonzero(np.abs(err[window:]) > tol) + window
        if contact or (outside.size and outside[-1] == len(t) - 1):
            settle = None
        else:
            settle = float(t[outside[-1] + 1]) if outside.size else 0.0
        last10 = t >= t[-1] - 10.0
        return {
            "final_error": float(np.mean(seps[last10]) - target),
            "ripple": float(np.max(np.abs(seps[last10] - target))),
            "settle": settle,
            "mean_reward": float(np.mean(rewards)),
            "max_xi2": float(np.max(xi2)),
            "switches": int(switches),
            "contact": contact,
            "duration": float(t[-1]),
        }
    finally:
        env.close()
