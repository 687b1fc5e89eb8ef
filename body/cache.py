"""Where the toolkit keeps its on-disk caches.

`REWIND_CACHE_DIR` (default `~/.cache/rewind`) holds everything; the Anny body model's
build cache goes to `$REWIND_CACHE_DIR/anny` unless `ANNY_CACHE_DIR` names another place.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    return Path(os.environ.get("REWIND_CACHE_DIR", Path.home() / ".cache" / "rewind"))


def anny_cache_dir() -> Path:
    explicit = os.environ.get("ANNY_CACHE_DIR")
    return Path(explicit) if explicit else cache_root() / "anny"
