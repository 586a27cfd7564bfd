"""The Bode scenarios (Figs. 3, 4, 7): MuJoCo's linearisation against the analytic H(s)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from comparisons import transfer
from comparisons.scenarios.result import (
    Metric,
    Progress,
    ScenarioResult,
    config_parameters,
    save_figure,
)
from mjcf import builder

#: The stated damping of the damped Bode curves (the paper's phase peaks are finite, so its
#: compliant mass had some damping it does not give): coefficient c of the force -c xi2'.
BODE_DAMPING = {"fig3": 0.2, "fig4": 0.5, "fig7": 0.3}
BODE_W = np.geomspace(0.1, 10.0, 801)
#: Frequencies within this log-distance of the undamped zero or pole are left out of the
#: MuJoCo-vs-analytic comparison (the response is singular or vanishes there).
BODE_EXCLUDE = 0.02


def bode_agreement(
    config: builder.SystemConfig, w: np.ndarray, damping: float | None = None
) -> tuple[float, float, dict[str, dict[str, list[float]]]]:
    """(max relative magnitude error, max phase error, curves) of MuJoCo vs the analytic H(s)."""
    analytic = transfer.bode(transfer.analytic_transfer(config, damping), w)
    mujoco = transfer.bode(transfer.mujoco_transfer(config, damping), w)
    w_z, w_p = transfer.zero_pole(config)
    keep = (np.abs(np.log(w / w_z)) > BODE_EXCLUDE) & (np.abs(np.log(w / w_p)) > BODE_EXCLUDE)
    mag_err = np.abs(mujoco[0][keep] / analytic[0][keep] - 1.0).max()
    dphase = np.angle(np.exp(1j * (mujoco[1][keep] - analytic[1][keep])))
    curves = {
        "analytic": {"mag": analytic[0].tolist(), "phase": analytic[1].tolist()},
        "mujoco": {"mag": mujoco[0].tolist(), "phase": mujoco[1].tolist()},
    }
    return float(mag_err), float(np.abs(dphase).max()), curves


def _bode_scenario(
    name: str, title: str, config: builder.SystemConfig, out: Path
) -> ScenarioResult:
    import matplotlib.pyplot as plt

    damping = BODE_DAMPING[name]
    mag_err, phase_err, curves = bode_agreement(config, BODE_W)
    mag_err_d, phase_err_d, curves_d = bode_agreement(config, BODE_W, damping)
    band = transfer.attraction_band(config, damping=0.0)
    band_d = transfer.attraction_band(config, damping=damping)
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for column, (c, b, label) in enumerate(
        ((0.0, band, "undamped"), (damping, band_d, f"damping c = {damping:g}"))
    ):
        transfer.plot_bode(
            axes[0, column], axes[1, column], transfer.paper_curves(config, BODE_W, c), b
        )
        axes[0, column].set_title(f"{title}: {label}", fontsize=9)
    path = save_figure(fig, out / f"{name}.png")
    w_z, w_p = transfer.zero_pole(config)

    def fmt(b):
        return "none" if b is None else f"({b[0]:.4f}, {b[1]:.4f}) rad/s"

    p1, p2 = (np.array(sp.position, dtype=float) for sp in config.spheres[:2])
    notes = [
        f"H is linearised about the spheres at rest at their start, centre distance "
        f"{np.linalg.norm(p2 - p1):g} (R = {config.spheres[0].R:g}); the damped magnitude "
        f"peaks at {np.max(curves_d['analytic']['mag']):.3g}",
        f"attraction band (input frequencies where the phase offset passes a quarter period in "
        f"the sense that attracts): undamped {fmt(band)}, edges sqrt(k/mu2) = {w_z:.4f} and the "
        f"pole {w_p:.4f}; with c = {damping:g}: {fmt(band_d)}",
        f"MuJoCo vs analytic, damped: magnitude {mag_err_d:.2g}, phase {phase_err_d:.2g} rad; "
        f"the damping c = {damping:g} is this product's choice (the paper gives none), and the "
        f"damped phase peaks at {np.degrees(np.max(np.abs(curves_d['analytic']['phase']))):.0f} "
        "degrees",
        "The band is the paper's criterion (the sign of Eq. 4 / Eq. 10 cross-term forces). The "
        "d-dependence of the effective masses adds a mean force that always attracts and is not "
        "small here, so rollouts attract slightly below the band edge (comparisons/transfer/).",
    ]
    if name == "fig3":
        notes.append(
            "The paper says that at a resonance this low the peak phase may not pass the "
            "threshold, so that attraction with only xi1 commanded may be impossible. With the "
            "paper's parameters the band exists undamped and with this damping; it closes for "
            f"c above {_closing_damping(config, damping):.3f}, a damping the paper does not state."
        )
    return ScenarioResult(
        name=name,
        title=title,
        metrics={
            "magnitude": Metric(mag_err, 0.01, "MuJoCo vs analytic |H|: max relative error"),
            "phase": Metric(phase_err, 0.02, "MuJoCo vs analytic arg H: max error (rad)"),
        },
        figure=path,
        data={
            "w": BODE_W.tolist(),
            **curves,
            "damped": {"damping": damping, "w": BODE_W.tolist(), **curves_d},
            "parameters": config_parameters(config, {}),
            "attraction_band": {"undamped": band, "damped": band_d},
            "excluded": f"|ln(w / w)| <= {BODE_EXCLUDE} around the zero {w_z} and pole {w_p}",
        },
        notes=notes,
    )


def _closing_damping(config: builder.SystemConfig, low: float) -> float:
    """The damping above which the attraction band is empty (bisection from `low`, which has a
    band, doubling until one has none)."""
    high = 2.0 * low
    while transfer.attraction_band(config, damping=high) is not None:
        low, high = high, 2.0 * high
    for _ in range(40):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if transfer.attraction_band(config, damping=mid) else (low, mid)
    return high


def fig3(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 3: transfer function x1' -> x2', line, mu = 5, k = 5 (resonance 1 rad/s)."""
    return _bode_scenario("fig3", "Fig. 3 (k = 5)", builder.line_compliant(k=5.0), out)


def fig4(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 4: transfer function x1' -> x2', line, mu = 5, k = 45 (resonance 3 rad/s)."""
    return _bode_scenario("fig4", "Fig. 4 (k = 45)", builder.line_compliant(k=45.0), out)


def fig7(out: Path, progress: Progress = None, horizon: float = 1.0) -> ScenarioResult:
    """Fig. 7: transfer function y1' -> y2', perpendicular, mu = 20, k = 30."""
    return _bode_scenario("fig7", "Fig. 7 (perpendicular)", builder.perpendicular(), out)
