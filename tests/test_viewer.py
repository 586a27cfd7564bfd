"""MuJoCo's own viewer loads and runs a shipped model with the fluid (needs Xvfb and
ImageMagick's `import` for the screenshot; slow)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

import mjcf

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        shutil.which("Xvfb") is None or shutil.which("import") is None,
        reason="needs Xvfb and ImageMagick (apt-get install xvfb imagemagick)",
    ),
]


def orange_pixels(path: str) -> int:
    """Pixels of the second shell's colour (0.9 0.5 0.3, shaded) in the 3-D view between the
    viewer's side panels (whose headers are red too)."""
    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=int)[40:440, 260:580]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(((r > b + 60) & (r > g + 20)).sum())


def run_viewer(xml: str, display: str, screenshot: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env["DISPLAY"] = display
    viewer = subprocess.Popen(
        [sys.executable, "-m", "mujoco.viewer", f"--mjcf={xml}"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    time.sleep(15.0)  # loads, registers the plugin on import mujoco, simulates
    alive = viewer.poll() is None
    subprocess.run(["import", "-display", display, "-window", "root", screenshot], check=True)
    viewer.kill()
    output = viewer.communicate()[0]
    assert alive, f"the viewer exited: {output[-2000:]}"
    return output


def test_python_m_mujoco_viewer_runs_the_fluid_model(tmp_path) -> None:
    display = ":97"
    server = subprocess.Popen(
        ["Xvfb", display, "-screen", "0", "1024x768x24"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)
        # control: a model whose plugin is unknown shows no spheres (the viewer keeps running
        # with "XML Error: plugin not found" on screen), so the check below can fail
        bad = tmp_path / "unknown_plugin.xml"
        bad.write_text(mjcf.path("line").read_text().replace("coupled_spheres.", "nowhere."))
        run_viewer(str(bad), display, str(tmp_path / "bad.png"))
        assert orange_pixels(str(tmp_path / "bad.png")) == 0
        run_viewer(str(mjcf.path("line")), display, str(tmp_path / "good.png"))
        assert orange_pixels(str(tmp_path / "good.png")) > 500
    finally:
        server.kill()
