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
from tracker.features import camera_rays, device_poses, ray_midpoints


def per_frame_config(part: str = "joint", **overrides) -> DenoiserConfig:
    """The per-frame regression baseline: all keypoints from the frame encoder alone, no
    temporal context, no diffusion."""
    return DenoiserConfig(**{**dict(part=part, dim=64, graph_blocks=2, graph_heads=4, temporal_layers=1,
                                    temporal_heads=4, window=0, diffusion=False), **overrides})


def triangulate(detections: np.ndarray, camera_poses: np.ndarray, rig: StereoRig) -> np.ndarray:
    """(T, 2, 56, 3) pixels + confidence, (T, 2, 4, 4) camera-to-world -> (T, 56, 3) world."""
    detections, camera_poses = torch.as_tensor(detections, dtype=torch.float64), torch.as_tensor(camera_poses, dtype=torch.float64)
    rays, origins, confidence = camera_rays(detections, camera_poses, rig)
    points, good = ray_midpoints(origins[:, 0], rays[:, 0], origins[:, 1], rays[:, 1], confidence[:, 0], confidence[:, 1])
    return _fill(points.numpy(), good.numpy(), device_poses(camera_poses, rig).numpy()[:, :3, 3])


def _fill(points: np.ndarray, good: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Carry each keypoint's last good estimate forward (and its first one backward)."""
    frames = np.arange(len(points))[:, None]
    last = np.maximum.accumulate(np.where(good, frames, -1), axis=0)
    first = np.where(good.any(0), np.argmax(good, axis=0), -1)
    source = np.where(last >= 0, last, first[None])
    keypoint = np.arange(points.shape[1])[None]
    filled = points[np.clip(source, 0, None), keypoint]
    return np.where((source >= 0)[..., None], filled, fallback[:, None])
