"""Regenerate the shipped MJCF files in mjcf/ from mjcf/builder.py (the paper's parameters) and
mjcf/swimmer3.py (the three-sphere swimmer)."""

from pathlib import Path

from mjcf import swimmer3
from mjcf.builder import write_all

if __name__ == "__main__":
    directory = Path(__file__).resolve().parent.parent / "mjcf"
    for path in [*write_all(directory), swimmer3.write(directory)]:
        print(f"wrote {path}")
