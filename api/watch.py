"""Which running work uses which profile, so that deleting a profile stops its use: the
work registers while it runs and checks its flag; a delete raises every flag of that
profile."""

from __future__ import annotations

import threading
from collections import defaultdict
from contextlib import contextmanager


class ProfileWatch:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users: dict[str, set[threading.Event]] = defaultdict(set)

    @contextmanager
    def using(self, profile_id: str | None):
        """An Event set when `profile_id` is deleted (never set for None)."""
        deleted = threading.Event()
        if profile_id is None:
            yield deleted
            return
        with self._lock:
            self._users[profile_id].add(deleted)
        try:
            yield deleted
        finally:
            with self._lock:
                self._users[profile_id].discard(deleted)
                if not self._users[profile_id]:
                    del self._users[profile_id]

    def deleted(self, profile_id: str) -> None:
        with self._lock:
            for flag in self._users.get(profile_id, ()):
                flag.set()
