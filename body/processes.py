"""Worker processes that do not outlive their parent."""

from __future__ import annotations

import os
import threading
import time


def exit_with_parent(poll_s: float = 1.0) -> None:
    """Call in a worker process (a pool's initializer): it exits within `poll_s` of its
    parent's death. A parent killed by a signal cannot shut its pool down, and its
    workers would otherwise run on, orphaned, holding the cores and writing files."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
