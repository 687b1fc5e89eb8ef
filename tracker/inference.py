"""Streaming and offline inference: body model, then hand model on the body's upper body.

`Tracker.step` takes one frame's detections and camera poses and returns its 56 world
keypoints at once, with constant work per frame: each model keeps, per sampling step,
the keys and values of its last `window` frames. `Tracker.run_offline` samples a whole
sequence at once; both draw the same per-frame noise, so they give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from body.cameras import StereoRig
from body.identity import IdentityPrior
from tracker.bone_lengths import PRIORS_WITH_LENGTHS, BoneHold, hold_bone_lengths, person_bone_lengths
from tracker.config import DiffusionConfig
from tracker.diffusion import NoiseSchedule
from tracker.features import (
    TARGET_SCALE,
    camera_features,
    device_poses,
    local_frames,
    observation_features,
    to_keypoints,
)
from tracker.networks import UPPER_BODY, Denoiser


def prior_input(kind: str, prior: IdentityPrior | None) -> torch.Tensor | None:
    """An identity prior as the (1, ...) input of a model conditioned on `kind`."""
    if kind == "none" or prior is None:
        return None
    if kind == "height":
        return torch.tensor([[prior.height_m]], dtype=torch.float32)
    if kind == "shape":
        if len(prior.shape) != 6:
            raise ValueError(f"the shape prior is the 6 Anny phenotypes; this profile has {prior.body_model} shape")
        return torch.tensor([prior.shape], dtype=torch.float32)
    if kind == "bones":
        return torch.as_tensor(prior.bone_lengths, dtype=torch.float32)[None]
    return torch.as_tensor(prior.exemplars, dtype=torch.float32)[None]


@dataclass
class _ModelState:
    model: Denoiser
    steps: list[int]
    identity: torch.Tensor | None = None
    caches: list = field(default_factory=list)


class Tracker:
    def __init__(self, body: Denoiser, hand: Denoiser | None, rig: StereoRig, body_steps: int = 10,
                 hand_steps: int = 10, seed: int = 0, diffusion: DiffusionConfig = DiffusionConfig(),
                 hold_bone_lengths: bool = False) -> None:
        """`hold_bone_lengths`: the output held to the bone lengths the person's prior gives
        (`tracker.bone_lengths`), as the body model's calibrated hold says (or, where it has
        none, every bone to its length), for a body model whose prior gives lengths."""
        if body.config.part not in ("body", "joint"):
            raise ValueError(f"the first model must be a body or joint model, not {body.config.part}")
        if hand is not None and (hand.config.part != "hand" or body.config.part == "joint"):
            raise ValueError("a hand model follows a body model")
        if hold_bone_lengths and body.config.prior not in PRIORS_WITH_LENGTHS:
            raise ValueError(f"holding bone lengths needs a body model whose prior gives them "
                             f"({', '.join(PRIORS_WITH_LENGTHS)}), not {body.config.prior!r}")
        self.rig, self.seed, self.hold_bone_lengths = rig, seed, hold_bone_lengths
        self.bone_hold = body.bone_hold or BoneHold()
        self.schedule = NoiseSchedule(diffusion)
        self.models = [_ModelState(body.eval(), self._steps(body, body_steps))]
        if hand is not None:
            self.models.append(_ModelState(hand.eval(), self._steps(hand, hand_steps)))
        self.reset()

    def _steps(self, model: Denoiser, count: int) -> list[int]:
        return self.schedule.sample_steps(count) + [0] if model.config.diffusion else [0]

    def reset(self, prior: IdentityPrior | None = None, sequence: int = 0) -> None:
        """Start a new sequence, for the person of `prior` (or nobody in particular).
        `sequence` numbers the sequences of one evaluation, so that each draws its own
        sampling noise (the same seed and sequence give the same noise, offline or streaming)."""
        self.frame = 0
        self.sequence = sequence
        self.previous: torch.Tensor | None = None
        self.bone_lengths = None  # (12,) metres, while held to a person's
        if self.hold_bone_lengths and prior is not None:
            self.bone_lengths = torch.as_tensor(person_bone_lengths(self.models[0].model.config.prior, prior))
        with torch.no_grad():
            for state in self.models:
                state.identity = state.model.identity_feature(prior_input(state.model.config.prior, prior), 1)
                state.caches = [None] * max(1, len(state.steps) - 1)

    def _noise(self, index: int, frame: int, count: int) -> torch.Tensor:
        generator = torch.Generator().manual_seed(((self.seed * 1_000_003 + self.sequence) * 10_000_019 + frame) * 7 + index)
        return torch.randn(1, 1, count, 3, generator=generator)

    @torch.no_grad()
    def step(self, detections: torch.Tensor, camera_poses: torch.Tensor) -> torch.Tensor:
        """detections (2, 56, 3) pixels + confidence, camera poses (2, 4, 4) camera-to-world
        -> (56, 3) world keypoints of this frame."""
        poses = torch.as_tensor(camera_poses, dtype=torch.float32)[None]
        frame = local_frames(device_poses(poses, self.rig))  # (1, 4, 4)
        camera = camera_features(poses, frame, self.previous)[None]  # (1, 1, 23)
        observations = observation_features(torch.as_tensor(detections, dtype=torch.float32)[None], poses, frame,
                                            self.rig)[None]
        self.previous = frame[0]
        body_local = None
        outputs = []
        for index, state in enumerate(self.models):
            upper = None if state.model.config.part != "hand" else body_local[:, :, UPPER_BODY]
            x = self._noise(index, self.frame, state.model.count)
            if not state.model.config.diffusion:
                x = torch.zeros_like(x)
            for s, (k, k_next) in enumerate(zip(state.steps[:-1] or [0], state.steps[1:] or [0])):
                x0, state.caches[s] = state.model.step(x, observations, camera, torch.tensor([k]), upper,
                                                       state.identity, state.caches[s])
                x = self.schedule.ddim_step(x, x0, k, k_next) if k_next > 0 else x0
            x = state.model.denormalize(x)
            outputs.append(x)
            if state.model.config.part == "body":
                body_local = x / TARGET_SCALE["body"]
        self.frame += 1
        return self._to_world(outputs, frame[None], body_local)[0, 0]

    def _to_world(self, outputs, frames, body_local):
        if len(outputs) == 2:
            world = to_keypoints("hand", outputs[1], frames, body_local)
        else:
            world = to_keypoints(self.models[0].model.config.part, outputs[0], frames)
        return world if self.bone_lengths is None else hold_bone_lengths(world, self.bone_lengths, self.bone_hold)

    @torch.no_grad()
    def run(self, detections: torch.Tensor, camera_poses: torch.Tensor) -> torch.Tensor:
        """(T, 2, 56, 3), (T, 2, 4, 4) -> (T, 56, 3), frame by frame."""
        return torch.stack([self.step(d, p) for d, p in zip(detections, camera_poses)])

    @torch.no_grad()
    def run_offline(self, detections: torch.Tensor, camera_poses: torch.Tensor) -> torch.Tensor:
        """(T, 2, 56, 3), (T, 2, 4, 4) -> (T, 56, 3), the whole sequence per sampling step."""
        poses = torch.as_tensor(camera_poses, dtype=torch.float32)
        frames = local_frames(device_poses(poses, self.rig))
        camera = camera_features(poses, frames)[None]
        observations = observation_features(torch.as_tensor(detections, dtype=torch.float32), poses, frames,
                                            self.rig)[None]
        t = len(poses)
        body_local, outputs = None, []
        for index, state in enumerate(self.models):
            model = state.model
            upper = None if model.config.part != "hand" else body_local[:, :, UPPER_BODY]
            x = torch.cat([self._noise(index, f, model.count) for f in range(t)], dim=1)
            if not model.config.diffusion:
                x = torch.zeros_like(x)
            for k, k_next in zip(state.steps[:-1] or [0], state.steps[1:] or [0]):
                x0 = model(x, observations, camera, torch.tensor([k]), upper, None, None, identity=state.identity)[0]
                x = self.schedule.ddim_step(x, x0, k, k_next) if k_next > 0 else x0
            x = model.denormalize(x)
            outputs.append(x)
            if model.config.part == "body":
                body_local = x / TARGET_SCALE["body"]
        self.frame += t
        return self._to_world(outputs, frames[None], body_local)[0]
