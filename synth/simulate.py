"""From an identity and a motion to everything a clip holds: world keypoints, head-
mounted camera poses (true and as a SLAM system would report them), what the cameras
observe, and optionally the rendered stereo images.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from body.cameras import StereoRig
from body.identity import IdentityPrior
from body.keypoint_file import KeypointSequence
from body.models.anny_model import AnnyBody
from synth.identity import SyntheticIdentity, stream
from synth.motion import Motion
from synth.observations import DetectorNoise, observe
from synth.rig import PoseNoise, RigConfig, default_rig, device_poses

_CHUNK = 256


@dataclass(frozen=True)
class SimulationConfig:
    rig: RigConfig = field(default_factory=RigConfig)
    pose_noise: PoseNoise | None = field(default_factory=PoseNoise)
    detector: DetectorNoise = field(default_factory=DetectorNoise)


@dataclass(frozen=True)
class SimulatedClip:
    fps: float
    keypoints: np.ndarray  # (T, 56, 3) world, ground truth
    true_camera_poses: np.ndarray  # (T, 2, 4, 4)
    camera_poses: np.ndarray  # (T, 2, 4, 4) as reported to the tracker
    observations: dict[str, np.ndarray]  # see synth.observations.observe
    prior: IdentityPrior
    images: dict[str, np.ndarray] | None = None  # view -> (T, H, W, 3) uint8 BGR

    def ground_truth(self) -> KeypointSequence:
        return KeypointSequence.from_keypoints(self.keypoints, self.fps, identity=self.prior)


def simulate(
    body: AnnyBody,
    identity: SyntheticIdentity,
    motion: Motion,
    seed: int,
    config: SimulationConfig = SimulationConfig(),
    rig: StereoRig | None = None,
    render: bool = False,
    prior: IdentityPrior | None = None,
) -> SimulatedClip:
    """Simulate `motion` (already performed by `identity`, feet on the floor)."""
    rig = rig or default_rig(config.rig)
    rng = np.random.default_rng([identity.seed, 99, seed])
    shape = identity.shape_tensor()
    keypoints, heads, vertices = [], [], []
    with torch.no_grad():
        for a in range(0, len(motion), _CHUNK):
            out = body(
                shape,
                torch.as_tensor(motion.rotations[a : a + _CHUNK], dtype=torch.float32),
                torch.as_tensor(motion.translation[a : a + _CHUNK], dtype=torch.float32),
                with_vertices=render,
            )
            keypoints.append(out.keypoints.double().numpy())
            heads.append(out.head_pose.double().numpy())
            if render:
                vertices.append(out.vertices.numpy())
    keypoints, heads = np.concatenate(keypoints), np.concatenate(heads)
    true_poses = rig.camera_poses(device_poses(heads, config.rig))
    reported = true_poses
    if config.pose_noise is not None:
        noisy_device = config.pose_noise.apply(device_poses(heads, config.rig), motion.fps, rng)
        reported = rig.camera_poses(noisy_device)

    images, occluded = None, None
    if render:
        from synth.render import Appearance, BodySurface, Scene, render_sequence

        images, occluded = render_sequence(
            rig, true_poses, np.concatenate(vertices), BodySurface.from_anny(body), keypoints,
            Appearance.random(int(stream(identity.seed, "appearance").integers(2**31))),
            Scene.random(int(rng.integers(2**31))),
        )
    observations = observe(rig, true_poses, keypoints, identity.height_m, config.detector, rng, occluded)
    return SimulatedClip(
        motion.fps, keypoints, true_poses, reported, observations, prior or identity.prior(body), images
    )
