"""Closed-loop separation control of ``line-hold`` by switching the frequency of xi1 (Fig. 5 idea).

The controller (its design from the transfer function, the switching law and the xi2 free-mode
damping) is :mod:`comparisons.controllers`; this script runs it from several starts and writes
the report.

Measured per start (written to ``results/line_hold_controller.md``): the final error (mean of
d - target over the last 10 s), the ripple (max |d - target| there), the settling time (after
which the trailing 5 s mean of d stays within ``--tol`` of the target), the mean task reward, the
largest |xi2| (it must stay off its 1.7 joint limit) and the number of frequency switches. The
default starts are 7, 8.5 and 9 with target 8 (a start at 8 is the rest state at the target: the
controller commands nothing and the error stays exactly 0; ``--starts 8`` checks it).

The default parameters are the paper's Fig. 5 (mu1 = 20). With the shipped line_compliant
(``--mu1 5 --duration 180``) the attainable mean force is about 3 times smaller (w_a = 3.325,
w_r = 4.5 rad/s); measured there with G = 2: settling 73-89 s from 7, 8.5 and 9, final errors
under 0.003.

Usage::

    PYTHONPATH=. MUJOCO_GL=egl .venv/bin/python scripts/line_hold_controller.py [--mu1 20]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from comparisons.controllers import SwitchingController, design, episode
from mjcf import builder

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mu1", type=float, default=20.0, help="mu1 (Fig. 5 uses 20)")
    parser.add_argument("--mu2", type=float, default=5.0)
    parser.add_argument("--k", type=float, default=45.0)
    parser.add_argument("--damping", type=float, default=0.0, help="xi2 joint damping")
    parser.add_argument("--target", type=float, default=8.0)
    parser.add_argument(
        "--starts",
        type=float,
        nargs="+",
        default=[7.0, 8.5, 9.0],
        help="initial separations (8 is the rest state at the target: nothing moves)",
    )
    parser.add_argument("--duration", type=float, default=120.0, help="seconds per run")
    parser.add_argument("--amplitude", type=float, default=1.5, help="max |xi1| command")
    parser.add_argument("--tol", type=float, default=0.05, help="settling band on the mean error")
    parser.add_argument(
        "--mode-gains",
        type=float,
        nargs="+",
        default=[2.0, 0.0],
        help="gains G of the xi2 free-mode damping to compare (0: frequency switching only)",
    )
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "line_hold_controller.md")
    args = parser.parse_args()

    task_kwargs = {"mu": (args.mu1, args.mu2), "k": args.k, "damping": args.damping}
    config = builder.line_compliant(**task_kwargs)
    xi2_reach = (1 - builder.MASS_RADIUS_FRACTION) * config.spheres[1].R  # |xi2| joint limit
    plan = design(config, args.target, args.amplitude, xi2_reach)
    probe = SwitchingController(config, plan, args.target, args.amplitude)
    header = (
        f"line-hold task (hydro_plugin.envs), model line_compliant with mu = ({args.mu1:g}, "
        f"{args.mu2:g}), k = {args.k:g}, xi2 damping = {args.damping:g}, rho = {config.rho:g}, "
        f"R = {config.spheres[0].R:g}; target separation {args.target:g}; A_max = "
        f"{args.amplitude:g}; {args.duration:g} s per run, control step 0.01 s."
    )
    lines = [
        "# line-hold: frequency-switching controller (scripts/line_hold_controller.py)\n",
        f"{header}\n",
        f"- attraction band at d = {args.target:g}: ({plan.band[0]:.4f}, {plan.band[1]:.4f}) "
        f"rad/s, from {plan.band_source}",
        f"- attract at w_a = {plan.w_attract:.3f} rad/s (worst-case mean force "
        f"{plan.f_attract:+.3e} per unit amplitude^2 over d in target +- 1; xi2/xi1 = "
        f"{plan.xi2_attract:.3f})",
        f"- repel at w_r = {plan.w_repel:.3f} rad/s ({plan.f_repel:+.3e}; xi2/xi1 = "
        f"{plan.xi2_repel:.3f})",
        f"- PD on the slow separation: Kp = {probe.kp:.4g}, Kd = {probe.kd:.4g}; xi2 free mode "
        f"at w_p = {probe.w_p:.4f} rad/s, damped at {probe.mode_damping_rate:.3f} /s per unit G "
        f"(linear estimate: {probe.mode_damping_rate / probe.mode_gain:.4f} G /s)",
        "- final error: mean of d - target over the last 10 s; ripple: max abs(d - target) "
        "there; settling: the time after which the trailing 5 s mean of d stays within "
        f"{args.tol:g} of the target",
        "",
    ]
    print("\n".join(lines), flush=True)
    t_all = time.perf_counter()
    for gain in args.mode_gains:
        title = (
            f"frequency switching + xi2 free-mode damping, G = {gain:g}"
            if gain
            else "frequency switching only (G = 0)"
        )
        table = [
            f"### {title}",
            "",
            "| start d0 | final error | ripple | settling time (s) | mean reward | max abs(xi2) "
            "| switches |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        print("\n".join(table), flush=True)
        for d0 in args.starts:
            t0 = time.perf_counter()
            r = episode(
                d0,
                task_kwargs,
                plan,
                target=args.target,
                amplitude=args.amplitude,
                duration=args.duration,
                tol=args.tol,
                mode_gain=gain,
            )
            settle = f"{r['settle']:.1f}" if r["settle"] is not None else "not settled"
            if r["contact"]:
                settle = f"contact at {r['duration']:.1f} s"
            row = (
                f"| {d0:g} | {r['final_error']:+.4f} | {r['ripple']:.4f} | {settle} | "
                f"{r['mean_reward']:.3f} | {r['max_xi2']:.3f} | {r['switches']} |"
            )
            table.append(row)
            print(row, f"  ({time.perf_counter() - t0:.0f} s wall)", flush=True)
        lines += table + [""]
    lines.append(f"Total wall time {time.perf_counter() - t_all:.0f} s (2 CPU cores).")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
