"""What every benchmark script shares: the machine line it reports, and how it ends (print its
markdown table and write it to --out)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def machine_line(load: bool = False) -> str:
    """'Machine: ...': processor, CPU count, OS, Python and mujoco versions, and (`load`) the load
    average when the measurement starts."""
    import mujoco

    line = (
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"{platform.system()} {platform.release()}; Python {platform.python_version()}, "
        f"mujoco {mujoco.__version__}"
    )
    if load:
        line += "; load average at start " + " ".join(f"{v:.2f}" for v in os.getloadavg())
    return line


def publish(rows: list[str], out: Path) -> str:
    """Join `rows` into markdown, print it and write it to `out` (its folder made); returns it."""
    text = "\n".join(rows) + "\n"
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text
