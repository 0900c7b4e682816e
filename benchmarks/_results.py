"""What a benchmark does with its measured result: print the report and, given a folder, keep
the result as JSON beside the report as Markdown."""

from __future__ import annotations

import json
from pathlib import Path


def publish(result: dict, lines: list[str], out: Path | None, stem: str = "results") -> None:
    """Print ``lines``; with ``out``, write ``out/<stem>.json`` (``result``) and ``<stem>.md``."""
    text = "\n".join(lines)
    print(text)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
        (out / f"{stem}.md").write_text(text + "\n")
