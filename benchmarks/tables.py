"""What the benchmarks share: printing a Markdown table and keeping it in a file a person can open."""
from __future__ import annotations

from pathlib import Path
from typing import Optional


def print_and_save(lines: list[str], out: Optional[Path]) -> None:
    table = "\n".join(lines) + "\n"
    print("\n" + table)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(table)
