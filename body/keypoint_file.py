"""The keypoint sequence file: the one format for ground truth and tracking results.

    {"format": "rewind.keypoints/1", "fps": 30.0, "frame": "world",
     "names": [56 names], "keypoints": [T x 56 x 3 metres], "timestamps": [T seconds],
     "identity": {...}}          # optional, ground truth only (body.identity schema)

Names may come in any order; they are reordered into the toolkit's layout on load.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from body import skeleton
from body.identity import IdentityError, IdentityPrior

KEYPOINTS_FORMAT = "rewind.keypoints/1"
FRAMES = ("world",)


class KeypointFileError(ValueError):
    """A keypoint sequence file that breaks the format; the message names file and field."""


@dataclass(frozen=True)
class KeypointSequence:
    keypoints: np.ndarray  # (T, 56, 3) metres
    timestamps: np.ndarray  # (T,) seconds
    fps: float = 30.0
    frame: str = "world"
    identity: IdentityPrior | None = None

    @classmethod
    def from_keypoints(cls, keypoints, fps: float = 30.0, identity: IdentityPrior | None = None) -> KeypointSequence:
        """A sequence sampled at `fps` from t = 0."""
        keypoints = np.asarray(keypoints, dtype=np.float64)
        return cls(keypoints, np.arange(len(keypoints)) / fps, fps, "world", identity)

    def __len__(self) -> int:
        return len(self.keypoints)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "format": KEYPOINTS_FORMAT,
            "fps": float(self.fps),
            "frame": self.frame,
            "names": list(skeleton.KEYPOINT_NAMES),
            "keypoints": np.round(self.keypoints, 6).tolist(),
            "timestamps": self.timestamps.tolist(),
        }
        if self.identity is not None:
            out["identity"] = self.identity.to_dict()
        return out


def save_keypoints(path: str | Path, sequence: KeypointSequence) -> None:
    """Write atomically, so a crash never leaves half a file behind."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(sequence.to_dict()))
    tmp.replace(path)


def load_keypoints(path: str | Path) -> KeypointSequence:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise KeypointFileError(f"{path}: no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise KeypointFileError(f"{path}: not valid JSON ({e})") from None
    return parse_keypoints(data, str(path))


def parse_keypoints(data: Any, where: str = "keypoints") -> KeypointSequence:
    def fail(field: str, problem: str):
        raise KeypointFileError(f"{where}: {field}: {problem}")

    if not isinstance(data, dict):
        fail("top level", f"expected a JSON object, got {type(data).__name__}")
    # the format first: another kind of file should be named as such, not for a missing field
    if data.get("format") != KEYPOINTS_FORMAT:
        got = f"a {data['format']!r} file" if "format" in data else "no format tag"
        fail("format", f"expected {KEYPOINTS_FORMAT!r} (a keypoint sequence, as `rewind track` writes), got {got}")
    for key in ("fps", "frame", "names", "keypoints", "timestamps"):
        if key not in data:
            fail(key, "missing")
    fps = data["fps"]
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        fail("fps", f"expected a positive number, got {fps!r}")
    if data["frame"] not in FRAMES:
        fail("frame", f"expected one of {list(FRAMES)}, got {data['frame']!r}")

    names = data["names"]
    if not isinstance(names, list) or len(names) != skeleton.NUM_KEYPOINTS:
        fail("names", f"expected {skeleton.NUM_KEYPOINTS} names, got {len(names) if isinstance(names, list) else names!r}")
    unknown = [n for n in names if n not in skeleton.INDEX]
    if unknown:
        fail("names", f"unknown keypoint name {unknown[0]!r}")
    missing = [n for n in skeleton.KEYPOINT_NAMES if n not in names]
    if missing:
        fail("names", f"missing {missing[0]!r} (a name is repeated)")

    try:
        keypoints = np.asarray(data["keypoints"], dtype=np.float64)
    except (ValueError, TypeError):
        fail("keypoints", "expected a T x 56 x 3 array of numbers")
    if keypoints.ndim != 3 or keypoints.shape[1:] != (skeleton.NUM_KEYPOINTS, 3) or len(keypoints) == 0:
        fail("keypoints", f"expected T x {skeleton.NUM_KEYPOINTS} x 3 with T >= 1, got shape {keypoints.shape}")
    bad = np.argwhere(~np.isfinite(keypoints))
    if len(bad):
        t, k, _ = bad[0]
        fail(f"keypoints[{t}][{k}]", f"not finite ({names[k]})")

    try:
        timestamps = np.asarray(data["timestamps"], dtype=np.float64)
    except (ValueError, TypeError):
        fail("timestamps", "expected a list of numbers")
    if timestamps.shape != (len(keypoints),):
        fail("timestamps", f"expected {len(keypoints)} values (one per frame), got shape {timestamps.shape}")
    if not np.isfinite(timestamps).all() or (np.diff(timestamps) <= 0).any():
        fail("timestamps", "must be finite and strictly increasing")

    identity = None
    if data.get("identity") is not None:
        try:
            identity = IdentityPrior.from_dict(data["identity"])
        except IdentityError as e:
            raise KeypointFileError(f"{where}: {e}") from None

    order = [names.index(n) for n in skeleton.KEYPOINT_NAMES]
    return KeypointSequence(keypoints[:, order], timestamps, float(fps), data["frame"], identity)
