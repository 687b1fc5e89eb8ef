"""API keys: `owner:key` pairs, each key's owner named by the operator.

A key is looked up with `hmac.compare_digest` against every configured key, so the time
an answer takes says nothing about how much of a guess was right. A bare `key` (no
owner) keeps working, with a warning: its owner is a name derived from a hash of the
key, and profiles stored before owners existed (whose owner field is the key itself)
stay visible to it, so none is orphaned and no key is ever written into a new profile.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import re
from dataclasses import dataclass

log = logging.getLogger(__name__)
OWNER = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.@-]{0,63}\Z")
MIN_KEY_LENGTH = 8


@dataclass(frozen=True)
class ApiKey:
    owner: str
    key: str = ""
    legacy_owner: str | None = None  # a bare key: the owner its older profiles were stored under

    def __repr__(self) -> str:  # never a key in a log or traceback
        return f"ApiKey(owner={self.owner!r})"

    def owns(self, profile_owner: str | None) -> bool:
        if profile_owner == self.owner:
            return True
        return (self.legacy_owner is not None and profile_owner is not None
                and hmac.compare_digest(profile_owner.encode(), self.legacy_owner.encode()))


def parse_keys(text: str) -> tuple[ApiKey, ...]:
    """`owner:key,owner:key` (the key may itself hold ':'); ValueError on a short key, a
    bad owner name or a key given twice."""
    keys = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        owner, sep, key = item.partition(":")
        if not sep:
            owner, key = "", item
        elif not OWNER.match(owner):
            raise ValueError(f"API key owner {owner!r}: expected 1-64 letters, digits, '_', '.', '@' or '-' "
                             "(write keys as owner:key)")
        if len(key) < MIN_KEY_LENGTH:
            raise ValueError(f"API keys must be at least {MIN_KEY_LENGTH} characters long")
        if not (key.isascii() and key.isprintable()) or key != key.strip():
            raise ValueError("API keys must be printable ASCII without surrounding spaces (they travel in a header)")
        earlier = find_key(tuple(keys), key)
        if earlier is not None:
            raise ValueError(f"an API key is given twice (for {earlier.owner!r} and {owner or 'a bare key'!r}): "
                             "each key must belong to one owner")
        if owner:
            keys.append(ApiKey(owner, key))
        else:
            derived = "key-" + hashlib.sha256(key.encode()).hexdigest()[:16]
            log.warning("a bare API key (no owner) is configured; its owner is %s: write it as owner:key", derived)
            keys.append(ApiKey(derived, key, legacy_owner=key))
    return tuple(keys)


def find_key(keys: tuple[ApiKey, ...], presented: object) -> ApiKey | None:
    """The configured key equal to `presented`, comparing with every key in constant time."""
    if not isinstance(presented, str) or not presented.isascii():  # keys are ASCII: nothing else can match
        return None
    candidate, found = presented.encode(), None
    for key in keys:
        if hmac.compare_digest(candidate, key.key.encode()):
            found = key
    return found
