"""The baselines that ignore what the cameras see: the mean pose at every device pose."""

import numpy as np
import torch

from synth.rig import default_rig
from tracker.baselines import mean_local_pose, mean_pose
from tracker.features import device_poses, local_frames, to_world


def _walk(frames: int) -> np.ndarray:
    """(T, 2, 4, 4) camera poses of a device walking along +X and turning."""
    rig = default_rig()
    yaw = np.linspace(0, 1.5, frames)
    device = np.tile(np.eye(4), (frames, 1, 1))
    device[:, 0, 0], device[:, 0, 1], device[:, 1, 0], device[:, 1, 1] = np.cos(yaw), -np.sin(yaw), np.sin(yaw), np.cos(yaw)
    device[:, :3, 3] = np.stack([np.linspace(0, 2, frames), np.zeros(frames), np.full(frames, 1.6)], 1)
    return np.stack([device @ np.asarray(rig.T_device_left), device @ np.asarray(rig.T_device_right)], axis=1)


def test_the_mean_pose_follows_the_device_and_nothing_else():
    rig = default_rig()
    poses = _walk(8)
    local = np.random.default_rng(0).normal(scale=0.3, size=(56, 3))
    placed = mean_pose(poses, rig, local)
    frames = local_frames(device_poses(torch.as_tensor(poses), rig))
    assert np.allclose(placed, to_world(torch.as_tensor(local).expand(8, -1, -1), frames).numpy())
    # the training clips' mean local pose of a body carried rigidly by the device is that body
    assert np.allclose(mean_local_pose(placed[None], poses[None], rig), local)
