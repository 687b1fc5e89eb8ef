"""Where a result came from: the code version recorded beside checkpoints and reports."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path


def code_version() -> str:
    """The git commit of this checkout, or "unknown" outside one (an installed wheel)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def file_digest(path: Path, length: int = 12) -> str:
    """The first `length` hex digits of a file's SHA-256: which weights made a result."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:length]
