"""Scripted-stroke baseline of the ``swimmer3-swim`` task (issue 10, item 9).

    python scripts/swimmer3_baseline.py [--time-limit 60] [--out results/swimmer3_baseline.md]
                                        [--omega W --timestep H]   (a model variant)

Runs one episode each of three policies through the dm_control environment and prints (and
with ``--out`` writes as Markdown) the mean reward and the distance the swimmer's centre
travelled:

- ``stroke``: the stroke d12 = 3 + 0.5 cos t, d23 = 3 + 0.5 sin t, phase-locked to the
  episode's clock (the action held over [t, t + dt] is the stroke at t + dt/2);
- ``reversed``: the same loop run the other way round (its mirror image, d12 and d23 swapped):
  it must swim the same distance the other way;
- ``zero``: the rest stroke (d12 = d23 = 3) held: it must not move.

Each episode starts at rest at the rest stroke, so the first cycle includes the servos' move
onto the loop; the displacement per cycle is measured between the ends of the whole cycles after
the first (t = 2 pi k) and compared with the reference's zero-impulse integral of the loop
(:func:`comparisons.mechanism.zero_impulse_displacement`).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from comparisons.scenarios.swimmer import reference_displacement, stroke
from hydro_plugin import envs
from hydro_plugin.envs.swimmer3 import centre_x, scripted_stroke

POLICIES = ("stroke", "reversed", "zero")


def run_episode(policy: str, time_limit: float, **model: float) -> dict[str, float]:
    """One episode of `policy`: mean reward, distance travelled, displacement per cycle.
    `model`: keywords of :func:`mjcf.swimmer3.build_spec` (the shipped model without)."""
    env = envs.load("swimmer3-swim", {"random": 0, **model}, {"time_limit": time_limit})
    try:
        ts = env.reset()
        dt = env.control_timestep()
        times, centres, rewards = [0.0], [centre_x(env.physics)], []
        while not ts.last():
            t = float(env.physics.data.time)
            if policy == "zero":
                action = np.zeros(2)
            else:
                action = scripted_stroke(t + 0.5 * dt, reverse=policy == "reversed")
            ts = env.step(action)
            rewards.append(ts.reward)
            times.append(float(env.physics.data.time))
            centres.append(centre_x(env.physics))
    finally:
        env.close()
    times_arr, centres_arr = np.array(times), np.array(centres)
    cycles = int(times_arr[-1] // (2.0 * math.pi))
    ends = np.interp(2.0 * math.pi * np.arange(1, cycles + 1), times_arr, centres_arr)
    per_cycle = float((ends[-1] - ends[0]) / (cycles - 1)) if cycles >= 2 else math.nan
    return {
        "mean_reward": float(np.mean(rewards)),
        "distance": float(centres_arr[-1] - centres_arr[0]),
        "return_times_dt": float(np.sum(rewards) * dt),
        "per_cycle": per_cycle,
        "cycles": cycles,
        "steps": len(rewards),
    }


def report(
    results: dict[str, dict[str, float]], delta: float, time_limit: float, model: dict
) -> str:
    """The results as a Markdown table, with the reference's displacement per cycle."""
    variant = ", ".join(f"{k} = {v:g}" for k, v in model.items()) or "the shipped model"
    lines = [
        f"# swimmer3-swim: scripted baseline ({time_limit:g} s episodes, {variant})",
        "",
        f"Reference zero-impulse displacement per cycle of the stroke: {delta:.7f} "
        f"(mean velocity {delta / (2 * math.pi):.6f}).",
        "",
        "| policy | mean reward | distance | per cycle (cycles 2..n) | per cycle / reference |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, r in results.items():
        rel = r["per_cycle"] / delta if delta else math.nan
        lines.append(
            f"| {name} | {r['mean_reward']:.6g} | {r['distance']:.6g} | {r['per_cycle']:.7f} | "
            f"{rel:+.5f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=60.0, help="episode length (s)")
    parser.add_argument("--out", type=Path, help="write the table as Markdown here")
    parser.add_argument("--omega", type=float, help="servo natural frequency (rad/s)")
    parser.add_argument("--timestep", type=float, help="physics timestep (s)")
    args = parser.parse_args(argv)
    if not args.time_limit > 0:
        parser.error(f"--time-limit must be positive, got {args.time_limit}")
    model = {k: v for k, v in (("omega", args.omega), ("timestep", args.timestep)) if v}
    delta = reference_displacement(stroke())
    results = {policy: run_episode(policy, args.time_limit, **model) for policy in POLICIES}
    text = report(results, delta, args.time_limit, model)
    print(text, end="")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
