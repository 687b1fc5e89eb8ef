"""Per-request temporary folders, where uploads (a person's photos among them) live while
a request runs: under the store, or a configured folder, never the shared /tmp.

Each folder is named after the process that owns it (its pid and start time, so a
reused pid is not mistaken for the owner) and removed when the request ends. At
start-up the folders of processes that are gone (a crash, a SIGKILL) are removed, and
those of live processes (another worker on the same store) are left alone.
"""

from __future__ import annotations

import logging
import os
import shutil
import uuid
from contextlib import contextmanager
from pathlib import Path

log = logging.getLogger(__name__)
PREFIX = "rewind-request-"


def _start_time(pid: int) -> str | None:
    """A process's start time (clock ticks since boot), or None when there is no such process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rpartition(")")[2].split()[19]  # field 22; the name in (...) may hold spaces


def _owner_tag() -> str:
    pid = os.getpid()
    return f"{pid}-{_start_time(pid) or 0}"


class Workspace:
    def __init__(self, root: Path) -> None:
        self.root = root

    @contextmanager
    def folder(self):
        """A new empty folder for one request, removed afterwards whatever happens."""
        path = self.root / f"{PREFIX}{_owner_tag()}-{uuid.uuid4().hex}"
        path.mkdir(mode=0o700)
        try:
            yield path
        finally:
            shutil.rmtree(path, ignore_errors=True)

    def sweep(self) -> int:
        """Create the root when missing; remove the folders whose owning process is gone;
        returns how many."""
        self.root.mkdir(parents=True, exist_ok=True)
        removed = 0
        for entry in self.root.iterdir():
            if not entry.name.startswith(PREFIX):
                continue
            pid, _, start = entry.name.removeprefix(PREFIX).partition("-")
            start = start.partition("-")[0]
            alive = pid.isdigit() and _start_time(int(pid)) == start
            if not alive:
                shutil.rmtree(entry, ignore_errors=True)
                removed += 1
        if removed:
            log.warning("removed %d request folder(s) left by stopped server processes", removed)
        return removed
