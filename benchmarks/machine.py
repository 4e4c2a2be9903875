"""What every benchmark table says about itself: the machine and a Markdown table."""

from __future__ import annotations

import os
import platform
from collections.abc import Iterable, Sequence
from datetime import date
from pathlib import Path


def cpu_name() -> str:
    """The CPU model from /proc/cpuinfo (Linux), else what the platform module says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def markdown_table(head: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """The lines of a Markdown table with header ``head``."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
    return lines


def machine_summary() -> str:
    """ "N cores, <CPU>, Python x.y.z": the start of every table's "Machine:" line."""
    return f"{os.cpu_count()} cores, {cpu_name()}, Python {platform.python_version()}"


def write_report(
    path: Path, title: str, about: str, head: Sequence[str], rows: Iterable[Sequence[object]]
) -> None:
    """Write "# title (today)", the ``about`` paragraph and the table to ``path``; say so."""
    lines = [f"# {title} ({date.today().isoformat()})", "", about, ""]
    lines += markdown_table(head, rows)
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")
