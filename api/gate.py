"""The bounded work queue: at most `queue_size` requests admitted (running or waiting),
at most `workers` computing; beyond that a request is turned away at once (503). A live
stream holds a place in the queue while open; its frames are small enough to run
without a worker."""

from __future__ import annotations

import threading
from contextlib import contextmanager


class QueueFull(Exception):
    pass


class WorkGate:
    def __init__(self, queue_size: int, workers: int) -> None:
        self._admitted = threading.BoundedSemaphore(queue_size)
        self._running = threading.BoundedSemaphore(workers)

    @contextmanager
    def admitted(self):
        """A place in the queue, or QueueFull at once."""
        if not self._admitted.acquire(blocking=False):
            raise QueueFull
        try:
            yield
        finally:
            self._admitted.release()

    @contextmanager
    def slot(self):
        """A place in the queue, then a worker (blocks until one is free: call it off the
        event loop)."""
        with self.admitted(), self._running:
            yield
