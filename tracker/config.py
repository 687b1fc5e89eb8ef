"""Frozen configurations of the REWIND networks and their training, saved inside every
checkpoint so that a model is rebuilt from its file alone."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

PARTS = ("body", "hand", "joint")
PRIORS = ("none", "height", "shape", "bones", "exemplar")


@dataclass(frozen=True)
class DenoiserConfig:
    """One denoising network: the body model (16 body keypoints), the hand model (the 40
    finger keypoints, relative to their wrists, conditioned on the upper body) or the
    joint body-hand ablation (all 56)."""

    part: str = "body"
    dim: int = 256  # feature width of the frame encoder and the temporal model
    graph_blocks: int = 1  # Graph Transformer blocks of the frame encoder
    graph_heads: int = 2
    temporal_layers: int = 1
    temporal_heads: int = 2
    window: int = 8  # ws: each frame attends to itself and its ws past frames
    prior: str = "none"  # identity conditioning through AdaIN
    prior_dropout: float = 0.0  # share of training windows whose prior is withheld
    diffusion: bool = True  # False: the "No Diffusion" ablation (plain regression)
    dropout: float = 0.0
    # the device's height above the floor as an input (the scale cue the relative camera
    # features lack); checkpoints from before it existed load with False
    head_height: bool = True
    # hand model: conditioned on the upper body (the cascade); False: the supplement's
    # "Sep. Body-Hand" variant, hands estimated apart from the body
    upper_condition: bool = True
    # the identity feature also enters the frame encoder, added to every joint token, so
    # that lifting each frame can use the person's proportions and posture (zero-initialised:
    # a model without it fine-tunes into one with it from the same function)
    frame_identity: bool = False
    # an exemplar model: every temporal layer also cross-attends from each frame to the
    # exemplars one by one (their encodings before the max-pool), so that a frame can take
    # posture from the exemplar it resembles, which one pooled feature cannot say
    # (zero-initialised, as frame_identity)
    exemplar_attention: bool = False

    def __post_init__(self) -> None:
        if self.part not in PARTS:
            raise ValueError(f"part must be one of {PARTS}, got {self.part!r}")
        if self.prior not in PRIORS:
            raise ValueError(f"prior must be one of {PRIORS}, got {self.prior!r}")
        if self.exemplar_attention and self.prior != "exemplar":
            raise ValueError(f"exemplar attention needs the exemplar prior, not {self.prior!r}")
        if self.dim % self.graph_heads or self.dim % self.temporal_heads or (self.dim // self.temporal_heads) % 2:
            raise ValueError("dim must divide into the heads, with an even width per temporal head (RoPE)")

    @classmethod
    def teacher(cls, **overrides) -> DenoiserConfig:
        """The paper's teacher: 3 Graph Transformer blocks and 3 temporal layers, dim 512, 4 heads, ws 20."""
        return cls(**{**dict(dim=512, graph_blocks=3, graph_heads=4, temporal_layers=3, temporal_heads=4, window=20),
                      **overrides})

    @classmethod
    def student(cls, **overrides) -> DenoiserConfig:
        """The paper's student: 1 block, 1 temporal layer, dim 256, 2 heads, ws 8."""
        return cls(**{**dict(dim=256, graph_blocks=1, graph_heads=2, temporal_layers=1, temporal_heads=2, window=8),
                      **overrides})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DenoiserConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{"head_height": False, **{k: v for k, v in data.items() if k in known}})


@dataclass(frozen=True)
class DiffusionConfig:
    steps: int = 1000  # K
    beta_start: float = 1e-4
    beta_end: float = 0.02
    sample_steps: int = 10  # DDIM steps at inference (1 for a one-step student)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class LossWeights:
    """L_simple + vel L_vel + foot L_foot + frame L_frame (+ distill L_distill); the velocity
    and foot weights rise to their late values for the last `late_fraction` of training
    (the paper: the last 10K of 2M steps)."""

    vel: float = 300.0
    foot: float = 100.0
    frame: float = 1.0
    distill: float = 1.0
    late_vel: float = 4000.0
    late_foot: float = 20000.0
    late_fraction: float = 0.005
    late_lr_scale: float = 0.1  # learning rate factor while the raised weights apply


DISTILL_TARGETS = ("sds", "one-step")
LR_DECAYS = ("constant", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    data: str = "data/synthetic"
    window: int = 50  # T frames per training window (the paper's 50)
    batch_size: int = 32
    steps: int = 2000
    learning_rate: float = 5e-5
    # "constant", or "cosine": the rate falls on a half cosine from `learning_rate` at step 0
    # to 0 at `steps` (an annealed end, where a constant rate leaves the weights circling
    # the minimum of a noisy loss)
    lr_decay: str = "constant"
    seed: int = 0
    validate_every: int = 250
    checkpoint_every: int = 250
    one_step: bool = False  # train at k = K only (a one-step model; with a teacher, distillation)
    distill_small_k: int = 50  # k_small of the SDS loss
    # what the student is distilled towards: "sds", the teacher's denoising of the student's
    # output re-noised to k_small (the paper; a draw of the teacher's), or "one-step", the
    # teacher's own estimate at k = K from the student's noise (the mean of its draws, which
    # MPJPE rewards: on real motion the teacher sampled once beats its 10 steps)
    distill_target: str = "sds"
    # CPU hours of training after which the run stops (None: run all `steps`); the late
    # loss weights belong to the last steps planned, so plan `steps` to fit the budget
    budget_hours: float | None = None
    # hand model: the std (m) of an offset per window and keypoint added to its true upper
    # body, standing in for the body model's errors it meets in the cascade (0: the paper's
    # true upper body)
    upper_noise_m: float = 0.0
    # hand model: "truth", or "predicted", the body model's own upper bodies stored with the
    # data (`rewind predict-upper`), in training and validation alike
    upper_from: str = "truth"
    # an exemplar model: its exemplars corrupted as enrolment's are (`tracker.augment.
    # enrolment_like`, fitted by `benchmarks.enrolment_noise`): every keypoint off by a
    # Gaussian of std `exemplar_noise_m`, each exemplar turned about its root by a rotation
    # vector of std `exemplar_rotation_deg` per axis, and `exemplar_swap` of them another
    # pose (all 0: the true poses, as the paper)
    exemplar_noise_m: float = 0.0
    exemplar_rotation_deg: float = 0.0
    exemplar_swap: float = 0.0
    # the gradient's norm is clipped to this (None: never): a paper-width student at
    # learning rate 1e-3 diverged without it (val MPJPE 59 -> 158 mm within 500 steps)
    max_grad_norm: float | None = 1.0
    losses: LossWeights = field(default_factory=LossWeights)

    def __post_init__(self) -> None:
        if self.distill_target not in DISTILL_TARGETS:
            raise ValueError(f"distill_target {self.distill_target!r}: one of {DISTILL_TARGETS}")
        if self.lr_decay not in LR_DECAYS:
            raise ValueError(f"lr_decay {self.lr_decay!r}: one of {LR_DECAYS}")

    @property
    def exemplar_noise(self) -> bool:
        """Whether an exemplar model's training exemplars are corrupted at all."""
        return max(self.exemplar_noise_m, self.exemplar_rotation_deg, self.exemplar_swap) > 0

    def learning_rate_at(self, step: int) -> float:
        """The learning rate of optimiser step `step` (0-based): the decay, then the late
        stage's scale while the raised loss weights apply."""
        lr = self.learning_rate
        if self.lr_decay == "cosine":
            lr *= 0.5 * (1 + math.cos(math.pi * min(step, self.steps) / max(1, self.steps)))
        if step >= self.steps * (1 - self.losses.late_fraction):
            lr *= self.losses.late_lr_scale
        return lr

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
