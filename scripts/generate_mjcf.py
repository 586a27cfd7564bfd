"""Regenerate the shipped MJCF files in mjcf/ from mjcf/builder.py (the paper's parameters)."""

from pathlib import Path

from mjcf.builder import write_all

if __name__ == "__main__":
    for path in write_all(Path(__file__).resolve().parent.parent / "mjcf"):
        print(f"wrote {path}")
