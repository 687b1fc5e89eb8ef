"""Shard folders on disk: `shard-00000/` holding one `.npy` per field, written whole or not
at all, so that a killed build leaves nothing a reader takes for data and a rerun resumes.

Each writer fills its own `<name>.<pid>.partial` folder and renames it into place. Two
processes writing the same shard (a build started twice) then never touch each other's
files: the first rename wins, and the later writer drops its copy (the same clips).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from pathlib import Path

import numpy as np

PARTIAL = ".partial"


def finished_shards(folder: str | Path) -> list[Path]:
    """The finished `shard-*` folders of `folder`, in order (partial ones left out)."""
    return sorted(p for p in Path(folder).glob("shard-[0-9]*") if not p.name.endswith(PARTIAL))


def _writer_alive(partial: Path) -> bool:
    """Whether the process whose pid names `partial` (`<name>.<pid>.partial`) still runs."""
    pid = partial.name[: -len(PARTIAL)].rpartition(".")[2]
    if not pid.isdigit():
        return False  # a legacy `<name>.partial`: its writer is long gone
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def write_shard(final: Path, arrays: Iterable[tuple[str, np.ndarray]]) -> bool:
    """Write `final/<key>.npy` for each (key, array), whole or not at all. `arrays` may be a
    generator: each array is saved as it comes. Returns False when another writer finished
    `final` first (its copy is kept, this one dropped)."""
    for stale in final.parent.glob(f"{final.name}*{PARTIAL}"):
        if not _writer_alive(stale):
            shutil.rmtree(stale, ignore_errors=True)  # what a killed writer left
    tmp = final.with_name(f"{final.name}.{os.getpid()}{PARTIAL}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        for key, array in arrays:
            np.save(tmp / f"{key}.npy", array)
        tmp.rename(final)
    except OSError:
        if not final.is_dir():
            raise
        return False
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return True
