"""Service configuration, from arguments or the environment."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path


def parse_keys(text: str) -> dict[str, str]:
    """`owner:key,owner:key` -> {key: owner}; a bare `key` is its own owner."""
    keys = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        owner, _, key = item.rpartition(":")
        if len(key) < 8:
            raise ValueError("API keys must be at least 8 characters long")
        keys[key] = owner or key
    return keys


@dataclass(frozen=True)
class Settings:
    store: Path = Path("profiles")
    api_keys: dict[str, str] = field(default_factory=dict)  # key -> owner; empty: no authentication
    max_upload_bytes: int = 200 * 2**20  # one request's body
    max_photos: int = 50
    max_clip_frames: int = 18_000  # ten minutes at 30 fps
    queue_size: int = 8  # requests running or waiting for a worker; more get 503
    workers: int = 1  # requests computing at once (the models share the CPU)
    retry_after_s: int = 5
    enrol_iterations: int = 3000

    @classmethod
    def from_env(cls, **overrides) -> Settings:
        env = {}
        if "REWIND_API_KEYS" in os.environ:
            env["api_keys"] = parse_keys(os.environ["REWIND_API_KEYS"])
        if "REWIND_PROFILE_STORE" in os.environ:
            env["store"] = Path(os.environ["REWIND_PROFILE_STORE"])
        for name, var in (("max_upload_bytes", "REWIND_MAX_UPLOAD_BYTES"), ("queue_size", "REWIND_QUEUE_SIZE"),
                          ("workers", "REWIND_WORKERS"), ("enrol_iterations", "REWIND_ENROL_ITERATIONS")):
            if var in os.environ:
                env[name] = int(os.environ[var])
        return cls(**{**env, **{k: v for k, v in overrides.items() if v is not None}})
