"""Time to load a model of N >= 3 spheres with the ``exact`` variant (issue 11, item "Cost").

    .venv/bin/python scripts/bench_exact_load.py [--counts 3 4 8] [--out FILE.md]

The models of scripts/bench_exact_step.py (unit spheres on a line, a square and a cube of side
2.5 radii, three slide joints each), and a chain of three at gaps of 0.1 R. Each is compiled
(``mujoco.MjModel.from_xml_string``) in a fresh Python process, after ``import hydro_plugin``,
so the time is what a user waits at the first load in a session: the plugin's init, the degree's
choice at qpos0 (A at each degree up to L) and the tables of the chosen degree (the pairs'
coefficient tables, the close pairs' reduction tables). Wall-clock seconds, one run each.

Two loads per case: the first with an empty table cache (a fresh COUPLED_SPHERES_CACHE folder:
every table is built), the second in another fresh process with the cache the first one
filled (:mod:`hydro_plugin.exact.disk_cache`: what every later process of the machine waits).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_manybody import configuration  # scripts/ is on sys.path when a script runs
from report import machine_line, publish

TOLERANCES = (1e-4, 1e-6, 1e-8)
_LOAD = """
import sys, time, warnings
warnings.simplefilter("ignore")
import mujoco, numpy as np
import hydro_plugin
from mjcf.spring_spheres import spring_spheres_xml
centres, tol = np.array(eval(sys.argv[1])), float(sys.argv[2])
xml = spring_spheres_xml(centres, "exact", tol, stiffness=3.0)
t = time.perf_counter()
model = mujoco.MjModel.from_xml_string(xml)
print(time.perf_counter() - t, hydro_plugin.check(model).degree)
"""


def load_seconds(centres, tol: float, cache: str) -> tuple[float, int]:
    """(seconds, L) of one load in a fresh process with the table cache folder `cache`."""
    env = {**os.environ, "COUPLED_SPHERES_CACHE": cache}
    out = subprocess.run([sys.executable, "-c", _LOAD, repr(centres.tolist()), repr(tol)],
                         capture_output=True, text=True, check=True, timeout=600,
                         env=env)  # fmt: skip
    seconds, L = out.stdout.split()[-2:]
    return float(seconds), int(L)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[3, 4, 8])
    parser.add_argument("--out", type=Path, default=Path("results/bench_exact_load.md"))
    args = parser.parse_args()
    import numpy as np

    cases = [(f"N = {n}, side 2.5 R", configuration(n, 2.5)) for n in args.counts]
    cases.append(("chain of 3, gaps 0.1 R", np.array([[0.0, 0, 0], [2.1, 0, 0], [4.2, 0, 0]])))
    lines = [
        "# `exact` with N >= 3 spheres: seconds to load a model (scripts/bench_exact_load.py)",
        "",
        f"{machine_line()}. Each load in a fresh process after `import hydro_plugin`; one run.",
        "",
        "| spheres | tolerance | L | first load, tables built (s) | next load, tables read (s) |",
        "|---|---|---|---|---|",
    ]
    for label, centres in cases:
        for tol in TOLERANCES:
            with tempfile.TemporaryDirectory(prefix="table-cache.") as cache:
                first, L = load_seconds(centres, tol, cache)
                second, L2 = load_seconds(centres, tol, cache)
            assert L2 == L, (label, tol, L, L2)
            lines.append(f"| {label} | {tol:g} | {L} | {first:.1f} | {second:.1f} |")
            print(lines[-1], flush=True)
    publish(lines, args.out)


if __name__ == "__main__":
    main()
