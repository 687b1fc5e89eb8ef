"""The mean-pose baseline's file: the (56, 3) mean pose of a dataset's training split in the
device's local frame, with where it came from (`rewind mean-pose` writes it; `rewind track
--model mean-pose` places it at every frame's device pose)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from body import skeleton

FORMAT = "rewind.mean-pose/1"


def save_mean_pose(path: str | Path, local_pose: np.ndarray, **provenance: Any) -> None:
    """Atomically write a (56, 3) local pose in metres and its provenance (`provenance`:
    command, data, code version...)."""
    local_pose = np.asarray(local_pose, dtype=np.float64)
    if local_pose.shape != (skeleton.NUM_KEYPOINTS, 3) or not np.isfinite(local_pose).all():
        raise ValueError(f"a mean pose is ({skeleton.NUM_KEYPOINTS}, 3) finite metres, got {local_pose.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "frame": "device-local", "units": "m", "keypoint_names": list(skeleton.KEYPOINT_NAMES),
               "keypoints": np.round(local_pose, 6).tolist(), **provenance}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1) + "\n")
    os.replace(tmp, path)


def load_mean_pose(path: str | Path) -> np.ndarray:
    """(56, 3) the local pose of a mean-pose file; ValueError saying what is wrong with it."""
    try:
        payload = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such mean-pose file") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{path}: not a mean-pose file ({FORMAT})")
    if payload.get("keypoint_names") != list(skeleton.KEYPOINT_NAMES):
        raise ValueError(f"{path}: its keypoints are not the toolkit's {skeleton.NUM_KEYPOINTS}")
    try:
        pose = np.asarray(payload["keypoints"], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{path}: keypoints: expected {skeleton.NUM_KEYPOINTS} [x, y, z] in metres") from None
    if pose.shape != (skeleton.NUM_KEYPOINTS, 3) or not np.isfinite(pose).all():
        raise ValueError(f"{path}: keypoints: expected {skeleton.NUM_KEYPOINTS} finite [x, y, z] in metres")
    return pose
