"""A tracked clip as a video: both fisheye views with the tracked skeleton projected
into them (green) over the 2D keypoints it was tracked from (red), beside a 3D view of
the skeleton from behind-left, in the device's local frame so the wearer stays centred."""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import torch

from body import skeleton
from tracker.features import device_poses, local_frames, to_local

PANEL = 320  # pixels per panel side
_BODY_COLOUR, _HAND_COLOUR, _OBSERVED = (60, 220, 60), (240, 180, 40), (40, 40, 230)


def _edges():
    return [(a, b, _BODY_COLOUR if max(a, b) < 16 else _HAND_COLOUR) for a, b in skeleton.GRAPH_EDGES]


def _draw_skeleton(image, uv, ok, scale=1.0):
    for a, b, colour in _edges():
        if ok[a] and ok[b]:
            cv2.line(image, tuple(np.round(uv[a] * scale).astype(int)), tuple(np.round(uv[b] * scale).astype(int)),
                     colour, 1, cv2.LINE_AA)


def _view_panel(image, camera, T_world_cam, keypoints, detections):
    """One fisheye view at PANEL x PANEL."""
    scale = PANEL / max(camera.width, camera.height)
    canvas = cv2.resize(image, (round(camera.width * scale), round(camera.height * scale))) if image is not None \
        else np.zeros((round(camera.height * scale), round(camera.width * scale), 3), np.uint8)
    uv, ok = camera.project_world(keypoints, T_world_cam)
    _draw_skeleton(canvas, np.asarray(uv), np.asarray(ok), scale)
    for u, v, c in detections:
        if c > 0:
            cv2.circle(canvas, (round(u * scale), round(v * scale)), 2, _OBSERVED, -1, cv2.LINE_AA)
    out = np.zeros((PANEL, PANEL, 3), np.uint8)
    out[:canvas.shape[0], :canvas.shape[1]] = canvas
    return out


def _skeleton_panel(local):
    """(56, 3) keypoints in the device's local frame (Z up, facing -Y) seen from
    behind-left and a little above, orthographically."""
    yaw, pitch = np.radians(-35.0), np.radians(15.0)
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    right = np.array([cy, sy, 0.0])
    up = np.array([-sy * sp, cy * sp, cp])
    centred = local - np.array([0.0, 0.0, -0.9])  # the device is about head height: centre the body
    uv = np.stack([centred @ right, -(centred @ up)], axis=-1) * (PANEL / 2.4) + PANEL / 2
    canvas = np.full((PANEL, PANEL, 3), 24, np.uint8)
    _draw_skeleton(canvas, uv, np.ones(len(uv), bool))
    return canvas


def write_video(path: str | Path, clip, keypoints: np.ndarray, detections: np.ndarray | None = None) -> Path:
    """Render `keypoints (T, 56, 3)` tracked from `clip` into an MP4 at the clip's rate,
    over the 2D `detections (T, 2, 56, 3)` they were tracked from (default: the clip's)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), clip.fps, (3 * PANEL, PANEL))
    if not writer.isOpened():
        raise OSError(f"cannot write a video to {path}")
    frames = local_frames(device_poses(torch.as_tensor(clip.camera_poses), clip.rig))
    local = to_local(torch.as_tensor(keypoints, dtype=frames.dtype), frames).numpy()
    views = [clip.frames(v) for v in ("left", "right")] if clip.images else [itertools.repeat(None)] * 2
    if detections is None:
        detections = clip.keypoints2d if clip.keypoints2d is not None else np.zeros((len(clip), 2, 56, 3))
    try:
        for t, left, right in zip(range(len(clip)), *views):
            panels = [_view_panel(image, camera, clip.camera_poses[t, k], keypoints[t], detections[t, k])
                      for k, (image, camera) in enumerate(zip((left, right), clip.rig.cameras))]
            panels.append(_skeleton_panel(local[t]))
            writer.write(np.concatenate(panels, axis=1))
    finally:
        writer.release()
    return path
