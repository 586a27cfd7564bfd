"""What every benchmark script shares: the machine line it reports, how many cores the machine
gives two busy processes right now, and how it ends (print its markdown table and write it to
--out)."""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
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


_BUSY = (
    "import time; t = time.perf_counter(); sum(range(20_000_000)); print(time.perf_counter() - t)"
)


def cores_available() -> float:
    """Throughput of two concurrent busy processes over one (pure Python, no I/O): what the
    machine gives two threads or workers of ours right now (an idle 2-core machine: 2)."""

    def run(n: int) -> float:
        procs = [
            subprocess.Popen([sys.executable, "-c", _BUSY], stdout=subprocess.PIPE, text=True)
            for _ in range(n)
        ]
        return max(float(p.communicate()[0]) for p in procs)

    one = statistics.median(run(1) for _ in range(3))
    two = statistics.median(run(2) for _ in range(3))
    return 2.0 * one / two


def publish(rows: list[str], out: Path) -> str:
    """Join `rows` into markdown, print it and write it to `out` (its folder made); returns it."""
    text = "\n".join(rows) + "\n"
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text
