"""Three spheres down to contact: the many-body solve with and without the pairs' near field.

For spheres 0 and 1 (unit radius) at surface gaps 0.1, 0.02 and 0 (touching), and sphere 2
either on their line 2.5 R beyond sphere 1 or off it near the gap: the error of the 9 x 9 A
(relative to its largest entry) of the plugin's solve (`kernel.near_field`: each pair's high
degrees reduced, `kernel.reduction`, and the pairs' converged coefficients added), of the plain
multipole solve (`kernel.manybody`) and of the numpy solve with the close pair reduced
(`exact.close_pairs`, pair at degree 400), against the degree L. Reference: the reduced solve at
L = 20 (its changes to L = 24 and to the pair at degree 800 are printed); at gap 0.1 also the
plain numpy solver at L = 30, independently. Then a sphere with two close neighbours (chains
and triangles at gaps 0.1 and 0.05), the plugin with and without the reduction; and a chain of
three down to contact against the chain's converged coaxial solve (exact.chain); a touching
triangle and L-shape against the matrix-free solve at degrees to 144, extrapolated
(exact.cluster); and for such clusters closing in from qpos0, the error at the gap where the
proximity warning starts. The numbers of docs/exact.md.

    .venv/bin/python scripts/near_contact.py --out results/exact/near_contact.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from report import machine_line, publish  # scripts/ is on sys.path when a script runs

from hydro_plugin.exact import chain, close_pairs, cluster, multipole
from hydro_plugin.kernel import manybody, near_field
from hydro_plugin.manybody_degree import choose_degree, slowest_pair, warning_rate

L_REF, L_PAIR = 20, 400
DEGREES = (6, 9, 12, 16, 20)
CHAIN_DEGREES = (9, 12, 16, 20)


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
        f"{machine_line()}. Error of A relative to its largest entry against the reduced solve "
        f"at L = {L_REF} (close pair at {L_PAIR}): corrected (the plugin's: many-body solve with "
        "each pair's high degrees reduced, plus its converged near field) / plain (the "
        "many-body solve alone) / reduced (the close pair's high degrees eliminated, numpy).",
        "",
        "| sphere 2 | gap / R | " + " | ".join(f"L = {L}" for L in DEGREES) + " |",
        "|---|---|" + "---|" * len(DEGREES),
    ]
    checks = []
    started = time.perf_counter()
    for shape in ("line", "off-line"):
        for gap in (0.1, 0.02, 0.0):
            centres = triple(gap, shape)
            P = centres.ravel()

            def reduced(L: int, L_pair: int = L_PAIR, centres=centres) -> np.ndarray:
                return close_pairs.reduced_added_mass(centres, radii, L, L_pair, [(0, 1)])

            ref = reduced(L_REF)
            scale = np.abs(ref).max()
            checks.append((shape, gap, "L = 24", np.abs(reduced(24) - ref).max() / scale))
            changed = np.abs(reduced(L_REF, 2 * L_PAIR) - ref).max() / scale
            checks.append((shape, gap, f"pair at {2 * L_PAIR}", changed))
            if gap > 0:
                plain_ref = multipole.added_mass_at(centres, radii, 30)
                checks.append(
                    (shape, gap, "plain numpy L = 30", np.abs(plain_ref - ref).max() / scale)
                )
            cells = []
            for L in DEGREES:
                corrected = near_field.evaluate(1.0, radii, P, zero, L)[0]
                plain = manybody.evaluate(1.0, radii, P, zero, L)[0]
                errors = (np.abs(X - ref).max() / scale for X in (corrected, plain, reduced(L)))
                cells.append("{:.0e} / {:.0e} / {:.0e}".format(*errors))
            lines.append(f"| {shape} | {gap:g} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
    lines += [
        "",
        "The reference against itself at a higher degree and against the plain solver:",
        "",
    ]
    lines += [f"- {shape}, gap {gap:g}, {what}: {err:.1e}" for shape, gap, what, err in checks]
    lines += chains()
    lines += touching_chain()
    lines += touching_clusters()
    lines += warning_threshold()
    lines += ["", f"({time.perf_counter() - started:.0f} s)"]
    publish(lines, args.out)


def _without_reduction(L: int) -> np.ndarray:
    """near_field.pack for three unit spheres with every pair's reduction table removed (the
    plugin's method before the reduction: each pair's converged near field only)."""
    near = near_field.pack(np.ones(3), L, 1e-8).copy()
    start = int(near[3])
    near[start + 5 : start + 5 + int(near[start + 4])] = -1.0
    return near


def chains() -> list[str]:
    """A sphere with two close neighbours (a chain of three, a triangle): the plugin reduces
    both of its pairs, each on its own. Reference: the numpy solve with both (all) pairs reduced
    the same way at L = 20, checked against the plain numpy solver at L = 30 (at these gaps
    both converge; at contact neither does)."""
    out = ["", "A sphere with two close neighbours (every pair at the gap): error of A with the",
           "pairs reduced (the plugin's) / without the reduction (each pair's near field only):",
           "", "| shape | gap / R | reference: L = 24 / plain L = 30 | L = 9 | L = 12 |",
           "|---|---|---|---|---|"]  # fmt: skip
    radii, zero = np.ones(3), np.zeros(9)
    for gap in (0.1, 0.05):
        d = 2.0 + gap
        shapes = {"chain": ([[0, 0, 0], [d, 0, 0], [2 * d, 0, 0]], [(0, 1), (1, 2)]),
                  "triangle": ([[0, 0, 0], [d, 0, 0], [d / 2, d * 3**0.5 / 2, 0]],
                               [(0, 1), (0, 2), (1, 2)])}  # fmt: skip
        for shape, (centres, pairs) in shapes.items():
            centres = np.array(centres, dtype=float)

            def reduced(L: int, centres=centres, pairs=pairs) -> np.ndarray:
                return close_pairs.reduced_added_mass(centres, radii, L, L_PAIR, pairs,
                                                      shared=True)  # fmt: skip

            ref = reduced(L_REF)
            scale = np.abs(ref).max()
            plain = multipole.added_mass_at(centres, radii, 30)
            checks = [np.abs(X - ref).max() / scale for X in (reduced(24), plain)]
            cells = []
            for L in (9, 12):
                scratch = np.zeros(int(near_field.scratch_size(3, L)))
                bare = manybody.evaluate_with(
                    near_field.corrected_terms, 1.0, radii, centres.ravel(), zero, L, scratch,
                    manybody.SOLVE_TOL, _without_reduction(L))[0]  # fmt: skip
                plugin = near_field.evaluate(1.0, radii, centres.ravel(), zero, L, 1e-8)[0]
                cells.append("{:.0e} / {:.0e}".format(
                    *(np.abs(X - ref).max() / scale for X in (plugin, bare))))  # fmt: skip
            out.append(f"| {shape} | {gap:g} | {checks[0]:.0e} / {checks[1]:.0e} | "
                       + " | ".join(cells) + " |")  # fmt: skip
            print(out[-1], flush=True)
    return out


def _plugin_table(intro: str, first: str, cases) -> list[str]:
    """`intro`, then a table row per (label, centres, (reference, its error estimate)) of three
    unit spheres (`first` the label's column): the error of the plugin's A against the
    reference at each of CHAIN_DEGREES."""
    out = ["", intro, "", f"| {first} | reference | " + " | ".join(
           f"L = {L}" for L in CHAIN_DEGREES) + " |", "|---|---|" + "---|" * len(CHAIN_DEGREES)]
    for label, centres, (ref, estimate) in cases:
        scale = np.abs(ref).max()
        cells = []
        for L in CHAIN_DEGREES:
            A = near_field.evaluate(1.0, np.ones(3), centres.ravel(), np.zeros(9), L, 1e-8)[0]
            cells.append(f"{np.abs(A - ref).max() / scale:.1e}")
        out.append(f"| {label} | {estimate:.0e} | " + " | ".join(cells) + " |")
        print(out[-1], flush=True)
    return out


def touching_chain() -> list[str]:
    """Three unit spheres on a line with both gaps equal, down to contact, against the coaxial
    solve of the whole chain (exact.chain: converged, extrapolated in L at contact): the
    plugin's A against its degree L, where the pairs' reduction does not see each other."""
    intro = ("Three spheres on a line, both gaps equal, against the chain's coaxial solve "
             "(hydro_plugin.exact.chain, degrees to 800; its own error estimate in the second "
             "column): error of the plugin's A against L:")  # fmt: skip
    gaps = (0.1, 0.05, 0.02, 0.0)
    return _plugin_table(intro, "gap / R", ((f"{gap:g}", c, chain.chain_added_mass(c, np.ones(3)))
                                            for gap in gaps for c in [_cluster("chain", gap)]))


def touching_clusters() -> list[str]:
    """Three touching unit spheres in a triangle and an L against the matrix-free solve
    extrapolated from degrees 36 to 144 (exact.cluster; its error estimate in the second
    column): the error of the plugin's A against its degree L."""
    intro = ("Three touching spheres off a line, against the matrix-free solve extrapolated from "
             "degrees 36 to 144 (hydro_plugin.exact.cluster; its own error estimate in the second "
             "column): error of the plugin's A against L:")  # fmt: skip
    shapes = ("triangle", "L-shape")
    return _plugin_table(intro, "shape", ((shape, c, cluster.cluster_added_mass(
        c, np.ones(3), progress=True)) for shape in shapes for c in [_cluster(shape, 0.0)]))


def _cluster(shape: str, gap: float) -> np.ndarray:
    d = 2.0 + gap
    return d * np.array({"chain": [[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                         "triangle": [[0, 0, 0], [1, 0, 0], [0.5, 0.5 * 3**0.5, 0]],
                         "L-shape": [[0, 0, 0], [1, 0, 0], [1, 1, 0]]}[shape], float)  # fmt: skip


def warning_threshold() -> list[str]:
    """Clusters of three unit spheres declared with gaps gap0 at qpos0 (the degree L chosen
    there for the tolerance), all gaps shrinking together: the gap below which the proximity
    warning fires (the slowest pair's rate above manybody_degree.warning_rate, by bisection)
    and the error of the plugin's A there, in units of the tolerance. Reference: the chain's
    coaxial solve on the line (its error estimate in the last column), else the plain numpy
    solve at L = 34 (its change from L = 30 there)."""
    out = ["", "Clusters closing in from qpos0 (all gaps equal): the plugin's error in units of "
           "the tolerance at qpos0, halfway, and at the gap where the proximity warning starts "
           "(it warns when its bound passes 10 x the tolerance):", "",
           "| shape | tolerance | gap0 / R | L | warns below gap / R | qpos0 | halfway | "
           "at the warning | reference's change |", "|---" * 9 + "|"]  # fmt: skip
    radii = np.ones(3)
    for shape, tol, gap0 in [("chain", 1e-4, 0.1), ("chain", 1e-6, 0.3), ("chain", 1e-6, 0.1),
                             ("triangle", 1e-4, 0.1), ("triangle", 1e-6, 0.2),
                             ("L-shape", 1e-4, 0.1), ("L-shape", 1e-6, 0.2)]:  # fmt: skip
        L = choose_degree(_cluster(shape, gap0), radii, tol)[0]
        threshold = warning_rate(slowest_pair(_cluster(shape, gap0), radii)[0], L)
        lo, hi = 0.0, gap0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            closer = slowest_pair(_cluster(shape, mid), radii)[0] > threshold
            lo, hi = (mid, hi) if closer else (lo, mid)
        cells, change = [], 0.0
        for gap in (gap0, 0.5 * (gap0 + hi), hi):
            centres = _cluster(shape, gap)
            if shape == "chain":
                ref, estimate = chain.chain_added_mass(centres, radii)
                change = max(change, estimate)
            else:
                ref = multipole.added_mass_at(centres, radii, 34)
                change = max(change, np.abs(multipole.added_mass_at(centres, radii, 30) - ref).max()
                             / np.abs(ref).max())  # fmt: skip
            A = near_field.evaluate(1.0, radii, centres.ravel(), np.zeros(9), L, tol)[0]
            cells.append(f"{np.abs(A - ref).max() / np.abs(ref).max() / tol:.2f}")
        out.append(f"| {shape} | {tol:g} | {gap0:g} | {L} | {hi:.4f} | " + " | ".join(cells)
                   + f" | {change:.0e} |")  # fmt: skip
        print(out[-1], flush=True)
    return out


if __name__ == "__main__":
    main()
