"""Service configuration, from arguments or the environment."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from api.keys import ApiKey, parse_keys
from enroll.fit import FitConfig
from enroll.photos import MAX_PHOTO_PIXELS


@dataclass(frozen=True)
class Settings:
    store: Path = Path("profiles")
    api_keys: tuple[ApiKey, ...] = ()  # empty: no authentication
    open_docs: bool = False  # with keys: /docs, /redoc and /openapi.json answer without one
    work_dir: Path | None = None  # per-request temporary folders; None: STORE/.requests
    max_upload_bytes: int = 200 * 2**20  # one request's body
    max_unpacked_bytes: int = 2**30  # all zip entries of one request, unpacked
    max_json_bytes: int = 128 * 2**20  # one JSON file (a 10-minute keypoints2d.json is about 61 MB)
    max_sidecar_bytes: int = 2**20  # one keypoint sidecar
    max_photos: int = 50
    max_photo_pixels: int = MAX_PHOTO_PIXELS  # after a JPEG's reduced-scale decode; at most the default
    max_clip_frames: int = 18_000  # ten minutes at 30 fps
    queue_size: int = 8  # requests (and open streams) running or waiting for a worker; more get 503
    workers: int = 1  # requests computing at once (the models share the CPU)
    stream_workers: int = 1  # stream frames computing at once, apart from the requests' workers
    stream_hello_timeout_s: float = 10.0  # a stream's first (header) message must come within this
    stream_idle_timeout_s: float = 30.0  # longest wait for a stream's next frame
    max_stream_frames: int = 108_000  # one hour at 30 fps
    max_stream_message_bytes: int = 64 * 2**10
    retry_after_s: int = 5
    enrol_iterations: int = FitConfig.iterations

    @classmethod
    def from_env(cls, **overrides) -> Settings:
        env = {}
        if "REWIND_API_KEYS" in os.environ:
            env["api_keys"] = parse_keys(os.environ["REWIND_API_KEYS"])
        for name, var in (("store", "REWIND_PROFILE_STORE"), ("work_dir", "REWIND_WORK_DIR")):
            if var in os.environ:
                env[name] = Path(os.environ[var])
        if "REWIND_OPEN_DOCS" in os.environ:
            env["open_docs"] = os.environ["REWIND_OPEN_DOCS"].lower() in ("1", "true", "yes")
        for name in ("max_upload_bytes", "max_unpacked_bytes", "max_json_bytes", "max_photo_pixels", "queue_size",
                     "workers", "stream_workers", "max_stream_frames", "enrol_iterations"):
            if (var := f"REWIND_{name.upper()}") in os.environ:
                env[name] = int(os.environ[var])
        for name in ("stream_hello_timeout_s", "stream_idle_timeout_s"):
            if (var := f"REWIND_{name.upper()}") in os.environ:
                env[name] = float(os.environ[var])
        return cls(**{**env, **{k: v for k, v in overrides.items() if v is not None}})
