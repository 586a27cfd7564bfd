"""Render a short episode of a coupled-sphere task to a video, offscreen.

    PYTHONPATH=. MUJOCO_GL=egl .venv/bin/python scripts/render_episode.py line-attract \
        --seconds 20 --speed 4 --out results/line-attract.mp4

Frames come from ``physics.render(camera_id="top")`` (MuJoCo's offscreen renderer; set
``MUJOCO_GL=egl`` or ``osmesa`` on a machine without a display). The policy is an open-loop
sinusoid per task (``--policy paper``, default: the paper's inputs -- Fig. 2's
``xi1 = cos t, xi2 = cos(t - 11 pi / 12)`` for line-attract, in-phase ``cos 4.5 t`` for line-repel,
``xi1 = sin 3.2 t`` for line-hold (Fig. 5's attracting frequency), Fig. 10's
``xi1 = cos 4t, xi2 = -cos 4t`` for planar-rendezvous), ``zero`` or ``random`` (uniform in the
action spec, seeded).

Writers, in order of preference, whichever is available: imageio (MP4 needs its ffmpeg plugin),
matplotlib's FFMpegWriter (needs an ``ffmpeg`` executable), an animated GIF through Pillow, and as a
last resort a folder of PNG frames. The output suffix is changed to what the writer produces (e.g.
``.gif`` when there is no ffmpeg); the path written is printed. Each frame carries a text overlay
(time, separation, reward) when Pillow is available.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from hydro_plugin import envs

ROOT = Path(__file__).resolve().parents[1]


def paper_policy(task: str):
    """Open-loop sinusoidal servo targets for `task`, as a function of time."""
    if task == "line-attract":
        return lambda t: np.array([math.cos(t), math.cos(t - 11 * math.pi / 12)])
    if task == "line-repel":
        return lambda t: np.array([math.cos(4.5 * t), math.cos(4.5 * t)])
    if task == "line-hold":
        return lambda t: np.array([1.5 * math.sin(3.2 * t)])
    if task == "planar-rendezvous":
        return lambda t: np.array([math.cos(4 * t), -math.cos(4 * t)])
    raise ValueError(f"no paper policy for {task!r}")


def annotate(frame: np.ndarray, text: str) -> np.ndarray:
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        return frame
    image = Image.fromarray(frame)
    ImageDraw.Draw(image).text((8, 6), text, fill=(230, 230, 230))
    return np.asarray(image)


def collect_frames(args: argparse.Namespace) -> tuple[list[np.ndarray], float]:
    env = envs.load(
        args.task,
        task_kwargs={"random": args.seed},
        environment_kwargs={"time_limit": args.seconds},
    )
    try:
        dt = env.control_timestep()
        frame_dt = args.speed / args.fps  # simulated seconds per video frame
        every = max(1, int(round(frame_dt / dt)))
        spec = env.action_spec()
        rng = np.random.default_rng(args.seed)
        if args.policy == "paper":
            sine = paper_policy(args.task)
            policy = lambda t: np.clip(sine(t), spec.minimum, spec.maximum)  # noqa: E731
        elif args.policy == "zero":
            policy = lambda t: np.zeros(spec.shape)  # noqa: E731
        else:
            policy = lambda t: rng.uniform(spec.minimum, spec.maximum)  # noqa: E731
        ts = env.reset()
        frames = []
        step = 0
        reward = 0.0
        while True:
            if step % every == 0:
                frame = env.physics.render(args.height, args.width, camera_id="top")
                text = (
                    f"{args.task}  t = {env.physics.data.time:6.2f} s  "
                    f"d = {env.physics.separation():.3f}  reward = {reward:.3f}"
                )
                frames.append(annotate(frame, text))
            if ts.last():
                break
            ts = env.step(policy(env.physics.data.time))
            reward = ts.reward
            step += 1
        return frames, args.fps
    finally:
        env.close()


def write(frames: list[np.ndarray], fps: float, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    try:  # imageio, MP4 through its ffmpeg plugin
        import imageio.v2 as imageio

        path = out.with_suffix(".mp4")
        imageio.mimwrite(path, frames, fps=fps)
        return path
    except Exception:  # noqa: BLE001 (not installed, or no ffmpeg plugin)
        pass
    if shutil.which("ffmpeg"):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import animation

        h, w = frames[0].shape[:2]
        fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
        ax = fig.add_axes([0, 0, 1, 1])
        ax.axis("off")
        image = ax.imshow(frames[0])
        path = out.with_suffix(".mp4")
        writer = animation.FFMpegWriter(fps=fps)
        with writer.saving(fig, str(path), dpi=100):
            for frame in frames:
                image.set_data(frame)
                writer.grab_frame()
        plt.close(fig)
        return path
    try:
        from PIL import Image

        path = out.with_suffix(".gif")
        images = [Image.fromarray(f) for f in frames]
        images[0].save(
            path,
            save_all=True,
            append_images=images[1:],
            duration=int(round(1000 / fps)),
            loop=0,
        )
        return path
    except ImportError:
        pass
    import matplotlib.image

    folder = out.with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    for i, frame in enumerate(frames):
        matplotlib.image.imsave(folder / f"frame_{i:05d}.png", frame)
    return folder


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", nargs="?", default="line-attract", choices=envs.TASK_NAMES)
    parser.add_argument("--policy", choices=("paper", "zero", "random"), default="paper")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time")
    parser.add_argument("--speed", type=float, default=2.0, help="simulated s per video s")
    parser.add_argument("--fps", type=float, default=20.0)
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=270)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="default results/<task>.mp4")
    args = parser.parse_args(argv)
    out = args.out or ROOT / "results" / f"{args.task}.mp4"
    frames, fps = collect_frames(args)
    path = write(frames, fps, out)
    print(f"wrote {path} ({len(frames)} frames, {fps:g} fps)")
    return path


if __name__ == "__main__":
    main(sys.argv[1:])
