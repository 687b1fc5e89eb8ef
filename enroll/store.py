"""The profile store: one folder per identity profile, safe with concurrent writers and
with writers killed mid-write.

    STORE/
      .lock                      taken (fcntl) by every writer
      <uuid>/profile.json        {"format": "rewind.profile/1", "id", "name", "created",
                                  "summary": {...}, "identity": rewind.identity/1}
      <uuid>/photos/...          only with keep_photos

A profile is assembled in a hidden staging folder `.staging-<uuid>` (files written,
fsynced) and appears by renaming that folder to `<uuid>`: readers see all of a profile
or nothing, and a writer that dies leaves only staging debris, which the next writer
removes. Deleting renames the profile away first, then removes it.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import re
import shutil
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from body.identity import IdentityError, IdentityPrior

PROFILE_FORMAT = "rewind.profile/1"
STORE_ENV = "REWIND_PROFILE_STORE"
log = logging.getLogger(__name__)
_ID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-4[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}\Z")  # \Z: no "id\n"
_STAGING, _TRASH = ".staging-", ".trash-"


class StoreError(Exception):
    """A store operation that cannot be done; the message says why."""


class ProfileNotFound(StoreError):
    pass


@dataclass(frozen=True)
class Profile:
    id: str
    name: str | None
    created: str
    summary: dict[str, Any]
    identity: IdentityPrior
    owner: str | None = None  # who may see it (an API key's owner), None: anyone with store access

    def to_dict(self) -> dict[str, Any]:
        return {"format": PROFILE_FORMAT, "id": self.id, "name": self.name, "created": self.created,
                "owner": self.owner, "summary": self.summary, "identity": self.identity.to_dict()}


def default_store() -> Path:
    return Path(os.environ.get(STORE_ENV, "profiles"))


def valid_id(profile_id: str) -> bool:
    """Profile ids are random UUIDs: anything else (paths included) is refused."""
    return bool(_ID.match(profile_id))


def _fsync_write(path: Path, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class ProfileStore:
    def __init__(self, root: str | Path | None = None) -> None:
        self.root = Path(root) if root is not None else default_store()

    @contextmanager
    def _locked(self):
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                self._clean_debris()
                yield
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def _clean_debris(self) -> None:
        """Remove what dead writers left (only ever called under the lock)."""
        for entry in self.root.iterdir():
            if entry.name.startswith((_STAGING, _TRASH)):
                shutil.rmtree(entry, ignore_errors=True)

    def add(self, identity: IdentityPrior, name: str | None = None, summary: dict | None = None,
            photos: list[Path] | None = None, owner: str | None = None) -> Profile:
        """Store a new profile (with copies of `photos` when given) and return it."""
        profile = Profile(str(uuid.uuid4()), name, datetime.now(timezone.utc).isoformat(timespec="seconds"),
                          summary or {}, identity, owner)
        with self._locked():
            staging = self.root / f"{_STAGING}{profile.id}"
            staging.mkdir()
            if photos:
                (staging / "photos").mkdir()
                for photo in photos:
                    shutil.copy2(photo, staging / "photos" / photo.name)
            _fsync_write(staging / "profile.json", json.dumps(profile.to_dict(), indent=1))
            _fsync_dir(staging)
            final = self.root / profile.id
            if final.exists():  # a UUID collision: never overwrite
                raise StoreError(f"profile {profile.id} already exists")
            os.rename(staging, final)
            _fsync_dir(self.root)
        return profile

    def get(self, profile_id: str) -> Profile:
        if not valid_id(profile_id):
            raise ProfileNotFound(f"{profile_id!r} is not a profile id (expected a UUID)")
        path = self.root / profile_id / "profile.json"
        if not path.is_file():
            raise ProfileNotFound(f"no profile {profile_id} in {self.root}")
        try:
            data = json.loads(path.read_text())
            if data.get("format") != PROFILE_FORMAT:
                raise StoreError(f"{path}: format {data.get('format')!r}, expected {PROFILE_FORMAT!r}")
            return Profile(data["id"], data.get("name"), data["created"], data.get("summary", {}),
                           IdentityPrior.from_dict(data["identity"]), data.get("owner"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, AttributeError,
                IdentityError) as e:
            raise StoreError(f"{path}: unreadable profile ({e})") from None

    def list(self) -> list[Profile]:
        """Every complete profile, oldest first; an unreadable one is logged and skipped,
        so one damaged file never hides the others."""
        if not self.root.is_dir():
            return []
        profiles = []
        for entry in self.root.iterdir():
            if entry.is_dir() and valid_id(entry.name) and (entry / "profile.json").is_file():
                try:
                    profiles.append(self.get(entry.name))
                except StoreError as e:
                    log.error("skipping a profile in the listing: %s", e)
        return sorted(profiles, key=lambda p: (str(p.created), p.id))

    def delete(self, profile_id: str) -> None:
        """Remove a profile and everything stored with it."""
        if not valid_id(profile_id):
            raise ProfileNotFound(f"{profile_id!r} is not a profile id (expected a UUID)")
        with self._locked():
            if not (self.root / profile_id).is_dir():
                raise ProfileNotFound(f"no profile {profile_id} in {self.root}")
            trash = self.root / f"{_TRASH}{profile_id}"
            os.rename(self.root / profile_id, trash)
            _fsync_dir(self.root)
            shutil.rmtree(trash)
