"""Per-frame baselines.

- Triangulation: each keypoint seen in both views is the confidence-weighted midpoint of
  the closest points of its two camera rays. A keypoint not triangulated in a frame keeps
  its last estimate (the first estimate for the frames before it; the device position
  if never seen).
- Per-frame regression (EgoPoseFormer-like): `per_frame_config`, the denoiser with no
  temporal context (window 0) and no diffusion, trained like the others.
"""

from __future__ import annotations

import numpy as np
import torch

from body.cameras import StereoRig
from tracker.config import DenoiserConfig
from tracker.features import device_poses

# rays closer to parallel than this (sine of their angle) give no depth
_MIN_PARALLAX = 1e-3


def per_frame_config(part: str = "body", **overrides) -> DenoiserConfig:
    """The per-frame regression baseline: frame encoder only, no temporal context."""
    return DenoiserConfig(**{**dict(part=part, dim=128, graph_blocks=2, graph_heads=4, temporal_layers=1,
                                    temporal_heads=4, window=0, diffusion=False), **overrides})


def triangulate(detections: np.ndarray, camera_poses: np.ndarray, rig: StereoRig) -> np.ndarray:
    """(T, 2, 56, 3) pixels + confidence, (T, 2, 4, 4) camera-to-world -> (T, 56, 3) world."""
    detections, camera_poses = np.asarray(detections, float), np.asarray(camera_poses, float)
    rays, centres, confidence = [], [], detections[..., 2]
    for v, camera in enumerate(rig.cameras):
        r, ok = camera.unproject(detections[:, v, :, :2])
        rays.append(np.einsum("tij,tkj->tki", camera_poses[:, v, :3, :3], r))
        centres.append(np.broadcast_to(camera_poses[:, v, None, :3, 3], r.shape))
        confidence[:, v] = np.where(ok, confidence[:, v], 0.0)
    (d1, d2), (c1, c2) = rays, centres
    w = c2 - c1
    b = np.sum(d1 * d2, -1)
    denom = 1 - b**2
    s = (np.sum(d1 * w, -1) - b * np.sum(d2 * w, -1)) / np.maximum(denom, 1e-12)
    t = (b * np.sum(d1 * w, -1) - np.sum(d2 * w, -1)) / np.maximum(denom, 1e-12)
    p1, p2 = c1 + s[..., None] * d1, c2 + t[..., None] * d2
    w1, w2 = confidence[:, 0], confidence[:, 1]
    good = (w1 > 0) & (w2 > 0) & (denom > _MIN_PARALLAX**2) & (s > 0) & (t > 0)
    points = (w1[..., None] * p1 + w2[..., None] * p2) / np.maximum(w1 + w2, 1e-12)[..., None]
    return _fill(points, good, device_poses(torch.as_tensor(camera_poses), rig).numpy()[:, :3, 3])


def _fill(points: np.ndarray, good: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Carry each keypoint's last good estimate forward (and its first one backward)."""
    frames = np.arange(len(points))[:, None]
    last = np.maximum.accumulate(np.where(good, frames, -1), axis=0)
    first = np.where(good.any(0), np.argmax(good, axis=0), -1)
    source = np.where(last >= 0, last, first[None])
    keypoint = np.arange(points.shape[1])[None]
    filled = points[np.clip(source, 0, None), keypoint]
    return np.where((source >= 0)[..., None], filled, fallback[:, None])
