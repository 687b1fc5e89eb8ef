"""From observations to network inputs and from network outputs back to the world.

Every frame has its own local frame: the origin at the device (the midpoint of the two
cameras), Z up, turned about the vertical so the device's heading is -Y (the canonical
facing of `body.identity`). The networks see and predict keypoints there, so nothing
depends on where in the world the wearer stands or which way they face; how the device
moved since the previous frame is an input.

Shapes: T frames; detections (T, 2, 56, 3) [u, v, confidence] in pixels; camera poses
(T, 2, 4, 4) camera-to-world.
"""

from __future__ import annotations

import torch

from body import skeleton
from body.cameras import StereoRig
from body.geometry import heading_rotation, invert_transform, rotmat_to_6d
from tracker.networks import HANDS, OBSERVATION_FEATURES, PART_KEYPOINTS, UPPER_BODY

# Hand targets are offsets from the wrist (about 0.1 m): scaled to unit-like values.
TARGET_SCALE = {"body": 1.0, "hand": 5.0, "joint": 1.0}
_WRISTS = torch.tensor([skeleton.INDEX["left_wrist"]] * 21 + [skeleton.INDEX["right_wrist"]] * 21)


def device_poses(camera_poses: torch.Tensor, rig: StereoRig) -> torch.Tensor:
    """(..., 2, 4, 4) camera-to-world -> (..., 4, 4) device-to-world (from the left camera)."""
    T_left_device = invert_transform(torch.as_tensor(rig.T_device_left, dtype=camera_poses.dtype))
    return camera_poses[..., 0, :, :] @ T_left_device


def local_frames(device: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) device poses -> (..., 4, 4) local-to-world frames (Z up, heading -Y)."""
    # forward: the horizontal parts of the optical axis and of the image's up direction,
    # so that a device looking straight down still has a heading
    forward = device[..., :3, 2] - device[..., :3, 1]
    frame = torch.zeros_like(device)
    frame[..., :3, :3] = heading_rotation(forward).transpose(-1, -2)
    frame[..., :3, 3] = device[..., :3, 3]
    frame[..., 3, 3] = 1.0
    return frame


def camera_features(camera_poses: torch.Tensor, frames: torch.Tensor, previous: torch.Tensor | None = None) -> torch.Tensor:
    """(..., T, 2, 4, 4), (..., T, 4, 4) -> (..., T, 23): each camera's 6D rotation and
    position in the frame's local frame, the device's displacement and turn since the
    previous frame (`previous` (..., 4, 4) before the first, else zero: causal), then the
    device's height above the floor. The world is gravity-aligned, Z up, the floor at z = 0
    (as SLAM with an IMU gives), so the local frame's camera rotations carry gravity and the
    height is the body's scale cue; a model without `head_height` reads the first 22."""
    world_local = invert_transform(frames)
    cams = world_local[..., None, :, :] @ camera_poses  # (..., T, 2, 4, 4)
    per_view = torch.cat([rotmat_to_6d(cams[..., :3, :3]), cams[..., :3, 3]], dim=-1).flatten(-2)
    before = torch.cat([frames[..., :1, :, :] if previous is None else previous[..., None, :, :],
                        frames[..., :-1, :, :]], dim=-3)
    delta = frames[..., :3, 3] - before[..., :3, 3]
    move = (frames[..., :3, :3].transpose(-1, -2) @ delta[..., None])[..., 0]
    turn = before[..., :3, :3].transpose(-1, -2) @ frames[..., :3, :3]
    yaw = torch.atan2(turn[..., 1, 0], turn[..., 0, 0])
    return torch.cat([per_view, move, yaw[..., None], frames[..., 2:3, 3]], dim=-1)


# rays closer to parallel than this (sine of their angle) give no depth
_MIN_PARALLAX = 1e-3


def ray_midpoints(o1, d1, o2, d2, w1, w2):
    """Confidence-weighted midpoints of the closest points of rays (o, d unit) (..., 3)
    and whether they are trustworthy (both seen, not parallel, in front of both)."""
    w = o2 - o1
    b = (d1 * d2).sum(-1)
    denom = 1 - b**2
    e, f = (d1 * w).sum(-1), (d2 * w).sum(-1)
    s = (e - b * f) / denom.clamp(min=1e-12)
    t = (b * e - f) / denom.clamp(min=1e-12)
    p1, p2 = o1 + s[..., None] * d1, o2 + t[..., None] * d2
    good = (w1 > 0) & (w2 > 0) & (denom > _MIN_PARALLAX**2) & (s > 0) & (t > 0)
    points = (w1[..., None] * p1 + w2[..., None] * p2) / (w1 + w2).clamp(min=1e-12)[..., None]
    return points, good


def camera_rays(detections: torch.Tensor, camera_poses: torch.Tensor, rig: StereoRig):
    """(..., 2, 56, 3) pixels + confidence, (..., 2, 4, 4) -> per view world rays
    (..., 2, 56, 3), their origins (..., 2, 1, 3) and confidences (..., 2, 56), zero where
    a keypoint was missed or its pixel has no ray."""
    rays, confidence = [], []
    for v, camera in enumerate(rig.cameras):
        r, ok = camera.unproject(detections[..., v, :, :2])
        rays.append(r @ camera_poses[..., v, None, :3, :3].transpose(-1, -2).squeeze(-3))
        confidence.append(torch.where(ok, detections[..., v, :, 2], torch.zeros_like(detections[..., v, :, 2])))
    return torch.stack(rays, -3), camera_poses[..., :, None, :3, 3], torch.stack(confidence, -2)


def observation_features(detections: torch.Tensor, camera_poses: torch.Tensor, frames: torch.Tensor,
                         rig: StereoRig) -> torch.Tensor:
    """(..., T, 2, 56, 3) detections -> (..., T, 56, 12) in the local frame: each view's
    viewing ray and confidence, then the rays' triangulated point and its validity. Rays
    rather than pixels: the geometry of any lens, and any rig, reaches the network the same way."""
    rays, origins, confidence = camera_rays(detections, camera_poses, rig)
    rotation = frames[..., None, None, :3, :3]  # local axes in world
    local_rays = (rays[..., None, :] @ rotation)[..., 0, :]  # (..., T, 2, 56, 3)
    local_origins = ((origins - frames[..., None, None, :3, 3])[..., None, :] @ rotation)[..., 0, :]
    seen = (confidence > 0)[..., None]
    local_rays = torch.where(seen, local_rays, torch.zeros_like(local_rays))
    point, good = ray_midpoints(local_origins[..., 0, :, :], local_rays[..., 0, :, :], local_origins[..., 1, :, :],
                                local_rays[..., 1, :, :], confidence[..., 0, :], confidence[..., 1, :])
    point = torch.where(good[..., None], point, torch.zeros_like(point))
    features = torch.cat([local_rays[..., 0, :, :], confidence[..., 0, :, None], local_rays[..., 1, :, :],
                          confidence[..., 1, :, None], point, good[..., None].to(point.dtype)], dim=-1)
    assert features.shape[-1] == OBSERVATION_FEATURES
    return features


def to_local(points: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """(..., N, 3) world -> local, frames (..., 4, 4)."""
    return (points - frames[..., None, :3, 3]) @ frames[..., :3, :3]


def to_world(points: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """(..., N, 3) local -> world, frames (..., 4, 4)."""
    return points @ frames[..., :3, :3].transpose(-1, -2) + frames[..., None, :3, 3]


def targets(part: str, keypoints: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """(..., 56, 3) world keypoints -> the part's training targets (..., N, 3): local
    positions, or for the hand model wrist-relative offsets in local axes."""
    local = to_local(keypoints, frames)
    if part == "hand":
        return (local[..., HANDS, :] - local[..., _WRISTS, :]) * TARGET_SCALE["hand"]
    return local[..., PART_KEYPOINTS[part], :] * TARGET_SCALE[part]


def upper_body(keypoints: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """(..., 56, 3) world -> (..., 8, 3) the hand model's upper-body condition, local."""
    return to_local(keypoints[..., UPPER_BODY, :], frames)


def to_keypoints(part: str, output: torch.Tensor, frames: torch.Tensor, body_local: torch.Tensor | None = None):
    """A model's output (..., N, 3) -> world keypoints (..., 56, 3). The hand model needs
    the body's local keypoints (..., 16, 3) for its wrists; the body model alone leaves
    the fingers at their wrists."""
    local = torch.zeros(*output.shape[:-2], skeleton.NUM_KEYPOINTS, 3, dtype=output.dtype, device=output.device)
    if part == "joint":
        local = output / TARGET_SCALE["joint"]
    else:
        body = output / TARGET_SCALE["body"] if part == "body" else body_local
        local[..., : skeleton.NUM_BODY, :] = body
        offsets = torch.zeros_like(local[..., HANDS, :])
        if part == "hand":
            offsets = output / TARGET_SCALE["hand"]
            offsets[..., [0, 21], :] = 0.0  # the wrists are the body model's
        local[..., HANDS, :] = local[..., _WRISTS, :] + offsets
    return to_world(local, frames)
