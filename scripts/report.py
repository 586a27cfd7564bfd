"""What every benchmark script ends with: print its markdown table and write it to --out."""

from __future__ import annotations

from pathlib import Path


def publish(rows: list[str], out: Path) -> str:
    """Join `rows` into markdown, print it and write it to `out` (its folder made); returns it."""
    text = "\n".join(rows) + "\n"
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text
