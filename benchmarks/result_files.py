"""The ``--json`` result file of the benchmark scripts: refused before any work when it exists, written at the end."""

import argparse
import json
from pathlib import Path
from typing import Any


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, default=None, help="also write the figures as JSON (never overwrites)")


def refuse_existing(parser: argparse.ArgumentParser, path: Path | None) -> None:
    """argparse's error (exit code 2) when ``path`` exists: nothing run, nothing written."""
    if path is not None and path.exists():
        parser.error(f"{path} exists; nothing was written")


def write_figures(path: Path | None, figures: dict[str, Any]) -> None:
    """``figures`` as JSON to ``path`` (nothing when None)."""
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=1) + "\n")
    print(f"wrote {path}")
