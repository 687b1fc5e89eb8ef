"""Training losses (MDM-style, as the paper's supplement): L_simple, L_vel, L_foot,
L_frame and the SDS distillation loss, kept apart from any training loop.

Predictions and targets are (B, T, N, 3) in the part's local representation
(`tracker.features`); the foot loss works in the world, where feet stand still.
"""

from __future__ import annotations

import torch

from body import skeleton
from tracker.features import to_keypoints

# MDM's foot contact: a ground-truth foot keypoint moving less than this per frame.
CONTACT_STEP_M = 0.01
FEET = list(skeleton.FEET)


def simple(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return ((pred - target) ** 2).mean()


def velocity(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return simple(pred[:, 1:] - pred[:, :-1], target[:, 1:] - target[:, :-1])


def foot(part: str, pred: torch.Tensor, gt_world: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """Squared displacement of predicted feet (world) where the true feet stand still."""
    if part == "hand":
        return pred.new_zeros(())
    feet = to_keypoints(part, pred, frames)[..., FEET, :]
    true_feet = gt_world[..., FEET, :]
    contact = ((true_feet[:, 1:] - true_feet[:, :-1]).norm(dim=-1) < CONTACT_STEP_M).float()
    step = ((feet[:, 1:] - feet[:, :-1]) ** 2).sum(-1)
    return (step * contact).mean()


def distill(student: torch.Tensor, teacher_denoised: torch.Tensor) -> torch.Tensor:
    """Pull the student's one-step output towards the frozen teacher's (which carries no
    gradient): SDS's denoising of the student's output re-noised, or the teacher's own
    one-step estimate (`TrainConfig.distill_target`)."""
    return simple(student, teacher_denoised.detach())
