"""Synthetic identities: a seed -> a body, a way of moving and a ground-truth identity prior.

Everything is drawn from independent random streams of the seed (shape, style,
exemplars, appearance), so changing how one is drawn never changes the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from body.identity import NUM_EXEMPLARS, IdentityPrior, canonicalize
from body.models.anny_model import AnnyBody
from synth.fingers import add_fingers, flexion_axes
from synth.grounding import ground_motion, pose_sequence
from synth.motion import Motion
from synth.procedural import ProceduralConfig, procedural_motion
from synth.style import MotionStyle, apply_style

POPULATION_HEIGHT_RANGE_M = (1.45, 2.05)
# Adult standing height by gender (mean, sd in metres), clipped to POPULATION_HEIGHT_RANGE_M.
HEIGHT_BY_GENDER = {0.0: (1.76, 0.09), 1.0: (1.63, 0.08)}
STREAM = {"shape": 0, "style": 1, "exemplars": 2, "appearance": 3, "motion": 4, "photo-frames": 5,
          "real-style": 6}


def stream(seed: int, name: str, *more: int) -> np.random.Generator:
    """The random stream `name` of identity `seed` (and of a clip, with `more`)."""
    return np.random.default_rng([seed, STREAM[name], *more])


@dataclass(frozen=True)
class SyntheticIdentity:
    seed: int
    shape: tuple[float, ...]  # Anny phenotypes, height solved for height_m
    height_m: float
    style: MotionStyle

    @classmethod
    def from_seed(cls, seed: int, body: AnnyBody) -> SyntheticIdentity:
        rng = stream(seed, "shape")
        gender = float(rng.random() < 0.5)
        base = body.shape_from_phenotype(
            gender=gender,
            age=float(rng.uniform(0.67, 0.85)),
            muscle=float(rng.uniform(0.15, 0.9)),
            weight=float(rng.uniform(0.15, 0.9)),
            proportions=float(rng.uniform(0.1, 0.9)),
        )
        mean, sd = HEIGHT_BY_GENDER[gender]
        height = float(np.clip(rng.normal(mean, sd), *POPULATION_HEIGHT_RANGE_M))
        shape = body.shape_for_height(height, base)
        return cls(seed, tuple(shape[0].tolist()), height, MotionStyle.random(stream(seed, "style")))

    def shape_tensor(self) -> torch.Tensor:
        return torch.tensor([self.shape], dtype=torch.float32)

    def perform(self, body: AnnyBody, motion: Motion, rng: np.random.Generator, plant: bool,
                fingers: bool = True) -> Motion:
        """`motion` in this person's style, with procedural fingers unless the motion
        has its own, its feet on the floor."""
        styled = apply_style(motion, self.style, body.joint_names)
        if fingers:
            styled = add_fingers(styled, body.joint_names, flexion_axes(body, self.shape_tensor()), rng,
                                 self.style.finger_curl)
        return ground_motion(body, self.shape_tensor(), styled, plant_horizontal=plant)

    def natural_motion(self, body: AnnyBody, seconds: float, *clip: int) -> Motion:
        """A procedural motion of this person; `clip` numbers separate the streams of
        different clips (and of the exemplars) so none shares frames with another."""
        rng = stream(self.seed, "motion", *clip)
        frames = int(round(seconds * 30.0))
        # a little extra source so that retiming by the style's tempo still covers `frames`
        source = procedural_motion(body.joint_names, int(rng.integers(2**31)),
                                   self._procedural((frames + 2) / 30.0 * self.style.tempo))
        return self.perform(body, source, rng, plant=True).window(0, frames)

    def _procedural(self, seconds: float) -> ProceduralConfig:
        """The procedural source as this person uses it: their mix of activities."""
        return ProceduralConfig(seconds=seconds, weights=self.style.activity_weights,
                                gesture_height=self.style.gesture_height)

    def exemplar_poses(self, body: AnnyBody, count: int = NUM_EXEMPLARS) -> Motion:
        """`count` mutually different natural poses of this person (world frame, as a
        motion of `count` frames), from a motion reserved for them: never from a clip."""
        rng = stream(self.seed, "exemplars")
        source = procedural_motion(body.joint_names, int(rng.integers(2**31)), self._procedural(30.0))
        motion = self.perform(body, source, rng, plant=True)
        # one pose from each of `count` equal stretches of the motion: typical poses of
        # the person, spread over all they did
        edges = np.linspace(0, len(motion), count + 1).astype(int)
        chosen = np.array([rng.integers(a, b) for a, b in zip(edges[:-1], edges[1:])])
        return Motion(motion.rotations[chosen], motion.translation[chosen], motion.fps)

    def prior(self, body: AnnyBody, num_exemplars: int = NUM_EXEMPLARS) -> IdentityPrior:
        """The ground-truth identity prior: height, shape, bone lengths and the
        exemplar poses in canonical form."""
        exemplars = canonicalize(pose_sequence(body, self.shape_tensor(), self.exemplar_poses(body, num_exemplars)))
        with torch.no_grad():
            bones = body.bone_lengths(self.shape_tensor())[0].double().numpy()
        return IdentityPrior(
            height_m=self.height_m,
            body_model=body.name,
            shape_names=body.shape_names,
            shape=self.shape,
            bone_lengths=bones,
            exemplars=exemplars,
            meta={"source": "synthetic ground truth", "identity_seed": self.seed, "style": self.style.to_dict()},
        )
