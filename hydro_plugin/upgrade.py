"""Command line: convert MJCF files from older fluid declarations to the current plugin form.

    python -m hydro_plugin.upgrade OLD.xml            # prints the converted file
    python -m hydro_plugin.upgrade OLD.xml -o NEW.xml
    python -m hydro_plugin.upgrade --in-place A.xml B.xml   (files already current are left)

The conversion is :func:`mjcf.upgrade.upgrade_xml` (same physics; see its module docstring).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjcf.upgrade import UpgradeError, is_legacy, upgrade_xml


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hydro_plugin.upgrade",
        description="Rewrite MJCF files that declare the fluid in an older form (<custom> "
        'hydro/density and hydro/spheres, or bodymass="shell+added") into the current '
        'coupled_spheres.fluid form (bodymass="shell"), with the same physics.',
    )
    parser.add_argument("files", nargs="+", type=Path, help="MJCF files in an older form")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-o", "--output", type=Path, help="write the one converted file here")
    group.add_argument("--in-place", action="store_true", help="overwrite each file")
    args = parser.parse_args(argv)
    if args.output is not None and len(args.files) != 1:
        parser.error("--output takes exactly one input file")
    status = 0
    for path in args.files:
        try:
            text = path.read_text()
            if args.in_place and not is_legacy(text):
                print(f"{path}: already in the current form; left as it is", file=sys.stderr)
                continue
            converted = upgrade_xml(text)
        except (OSError, UpgradeError) as exc:
            print(f"error: {path}: {exc}", file=sys.stderr)
            status = 1
            continue
        if args.in_place:
            path.write_text(converted)
        elif args.output is not None:
            args.output.write_text(converted)
        else:
            sys.stdout.write(converted)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
