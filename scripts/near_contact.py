"""Three spheres down to contact: the many-body solve with and without the pairs' near field.

For spheres 0 and 1 (unit radius) at surface gaps 0.1, 0.02 and 0 (touching), and sphere 2
either on their line 2.5 R beyond sphere 1 or off it near the gap: the error of the 9 x 9 A
(relative to its largest entry) of the plugin's solve (`kernel.near_field`, the pairs' converged
coefficients added) and of the plain multipole solve (`kernel.manybody`), against the degree L.
Reference: the corrected solve at L = 30; at gap 0.1 also the plain numpy solver at L = 30,
independently (its distance to the reference is printed). The numbers of docs/exact.md.

    .venv/bin/python scripts/near_contact.py --out results/exact/near_contact.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

from hydro_plugin.exact import multipole
from hydro_plugin.kernel import manybody, near_field

L_REF = 30
DEGREES = (6, 9, 12, 16, 20)


def triple(gap: float, shape: str) -> np.ndarray:
    d = 2.0 + gap
    third = [d + 2.5, 0.0, 0.0] if shape == "line" else [d / 2, 2.3, 0.4]
    return np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0], third])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/exact/near_contact.md"))
    args = parser.parse_args()
    radii, zero = np.ones(3), np.zeros(9)
    lines = [
        "# Three spheres down to contact (scripts/near_contact.py)",
        "",
        f"{machine_line()}. Error of A relative to its largest entry against the corrected solve "
        f"at L = {L_REF}: corrected (the plugin's: many-body solve plus each pair's converged "
        "near field) / plain (the many-body solve alone).",
        "",
        "| sphere 2 | gap / R | " + " | ".join(f"L = {L}" for L in DEGREES) + " |",
        "|---|---|" + "---|" * len(DEGREES),
    ]
    checks = []
    started = time.perf_counter()
    for shape in ("line", "off-line"):
        for gap in (0.1, 0.02, 0.0):
            P = triple(gap, shape).ravel()
            ref = near_field.evaluate(1.0, radii, P, zero, L_REF)[0]
            scale = np.abs(ref).max()
            if gap > 0:
                plain_ref = multipole.added_mass_at(triple(gap, shape), radii, L_REF)
                checks.append((shape, gap, np.abs(plain_ref - ref).max() / scale))
            cells = []
            for L in DEGREES:
                corrected = near_field.evaluate(1.0, radii, P, zero, L)[0]
                plain = manybody.evaluate(1.0, radii, P, zero, L)[0]
                errors = (np.abs(X - ref).max() / scale for X in (corrected, plain))
                cells.append("{:.0e} / {:.0e}".format(*errors))
            lines.append(f"| {shape} | {gap:g} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
    lines += ["", f"The reference against the plain numpy solver at L = {L_REF} (gaps > 0):", ""]
    lines += [f"- {shape}, gap {gap:g}: {err:.1e}" for shape, gap, err in checks]
    lines += ["", f"({time.perf_counter() - started:.0f} s)"]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
