"""Per-frame baselines.

- Triangulation: each keypoint seen in both views is the confidence-weighted midpoint of
  the closest points of its two camera rays. A keypoint not triangulated in a frame keeps
  its last estimate (the first estimate for the frames before it; the device position
  if never seen).
- Mean pose: the training split's mean pose in the device's local frame, placed at every
  frame's device pose; it ignores what the cameras see (the baseline that ignores the input).
- Per-frame regression (EgoPoseFormer-like): `per_frame_config`, the denoiser with no
  temporal context (window 0) and no diffusion, trained like the others.
"""

from __future__ import annotations

import numpy as np
import torch

from body.cameras import StereoRig
from tracker.config import DenoiserConfig
from tracker.features import camera_rays, device_poses, local_frames, ray_midpoints, to_local, to_world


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


def mean_local_pose(keypoints: np.ndarray, camera_poses: np.ndarray, rig: StereoRig) -> np.ndarray:
    """(N, T, 56, 3) world keypoints and (N, T, 2, 4, 4) camera poses of training clips ->
    (56, 3) their mean pose in the device's local frame."""
    frames = local_frames(device_poses(torch.as_tensor(camera_poses, dtype=torch.float64), rig))
    return to_local(torch.as_tensor(keypoints, dtype=torch.float64), frames).mean(dim=(0, 1)).numpy()


def mean_pose(camera_poses: np.ndarray, rig: StereoRig, local_pose: np.ndarray) -> np.ndarray:
    """(T, 2, 4, 4) camera poses, a (56, 3) local pose -> (T, 56, 3) that pose at every frame."""
    frames = local_frames(device_poses(torch.as_tensor(camera_poses, dtype=torch.float64), rig))
    return to_world(torch.as_tensor(local_pose, dtype=torch.float64).expand(len(frames), -1, -1), frames).numpy()
