"""The bounded work queue: at most `queue_size` requests admitted (running or waiting),
at most `workers` computing; beyond that a request is turned away at once (503). A live
stream holds a place in the queue while open (once it has authenticated), and each of
its frames computes under a stream worker: `stream_workers` of them, apart from the
requests' workers, so a frame never waits behind a long enrolment."""

from __future__ import annotations

import threading
from contextlib import contextmanager


class QueueFull(Exception):
    pass


class WorkGate:
    def __init__(self, queue_size: int, workers: int, stream_workers: int) -> None:
        self._admitted = threading.BoundedSemaphore(queue_size)
        self._running = threading.BoundedSemaphore(workers)
        self._streaming = threading.BoundedSemaphore(stream_workers)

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

    @contextmanager
    def stream_slot(self):
        """A stream worker for one frame (blocks: call it off the event loop)."""
        with self._streaming:
            yield
