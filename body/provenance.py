"""Where a result came from: the code version recorded beside checkpoints and reports."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

RESULTS = "benchmarks/results"  # the benchmarks' reports, relative to the checkout's root


def code_version(root: Path | None = None) -> str:
    """The git commit of the checkout at `root` (default: this one), with "+dirty" where
    its tracked files differ from that commit, so that a result made by uncommitted code
    does not pass for the commit's; "unknown" outside a checkout (an installed wheel).
    Results written under RESULTS are outputs, not code: one benchmark's fresh results do
    not mark the next one's as made by uncommitted code."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True,
                              cwd=root or Path(__file__).resolve().parent).stdout.strip()

    try:
        changed = git("status", "--porcelain", "--untracked-files=no", "--", ":(top)", f":(top,exclude){RESULTS}")
        return git("rev-parse", "HEAD") + ("+dirty" if changed else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def file_digest(path: Path, length: int = 12) -> str:
    """The first `length` hex digits of a file's SHA-256: which weights made a result."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:length]
