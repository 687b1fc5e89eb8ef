"""Evaluation metrics, in millimetres, batched over frames.

Every function takes predicted and ground-truth keypoints `(..., T, 56, 3)` in metres
(any leading axes are frames too) and returns the mean over all of them.

- MPJPE body: mean L2 over the 16 body keypoints, no alignment.
- PA-MPJPE body: per-frame similarity Procrustes (rotation, translation, scale) first.
- Hand MPJPE: each hand's 21 MANO-order keypoints relative to its own wrist (the wrist
  itself contributes 0), left and right averaged (EgoWholeMocap convention).
- Hand PA-MPJPE: per-frame, per-hand similarity Procrustes on the 21 keypoints.
- Bone Err.: mean |predicted - true| length over the `skeleton.BONES` segments.
- Foot Skate and Foot Height Err.: see `foot_skate` and `foot_height_err`.

`checked_metrics` is what reports use: a metric that cannot be computed is None, with
the reason, never NaN.
"""

from __future__ import annotations

import math

import torch

from body import skeleton
from body.geometry import procrustes_align
from body.models.base import segment_lengths

MM = 1000.0
# Foot contact: a foot keypoint touches the floor (z = 0) while it is below these
# heights, about 2 cm above where it rests on an average adult standing still (ankle
# 8 cm, ball of the foot 3 cm): the EgoEgo / EgoAllo style height-threshold contact.
CONTACT_HEIGHT_M = {"ankle": 0.10, "toe": 0.05}

_BODY = list(skeleton.BODY)
_HANDS = [list(h) for h in skeleton.HANDS]
_FOOT = [skeleton.INDEX[f"{s}_{p}"] for p in CONTACT_HEIGHT_M for s in ("left", "right")]
_FOOT_THRESHOLD = [CONTACT_HEIGHT_M[p] for p in CONTACT_HEIGHT_M for _ in ("left", "right")]
# A hand whose 21 keypoints all lie within this of its wrist has no fingers (a body
# model tracked without a hand model leaves them there).
_COLLAPSED_HAND_M = 1e-6
NO_CONTACT = "the true feet never touch the floor in this sequence"
NO_FINGERS = ("the prediction has no finger keypoints (all on the wrists: tracked without a hand model, "
              "e.g. with --no-hands)")


def _errors(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    return (pred - gt).norm(dim=-1)


def mpjpe_body(pred: torch.Tensor, gt: torch.Tensor) -> float:
    return float(_errors(pred[..., _BODY, :], gt[..., _BODY, :]).mean() * MM)


def pa_mpjpe_body(pred: torch.Tensor, gt: torch.Tensor) -> float:
    p, g = pred[..., _BODY, :], gt[..., _BODY, :]
    return float(_errors(procrustes_align(p, g), g).mean() * MM)


def _wrist_relative(kp: torch.Tensor) -> torch.Tensor:
    """(..., 56, 3) -> (..., 2, 21, 3): both hands, each relative to its wrist."""
    hands = torch.stack([kp[..., h, :] for h in _HANDS], dim=-3)
    return hands - hands[..., :1, :]


def mpjpe_hand(pred: torch.Tensor, gt: torch.Tensor) -> float:
    return float(_errors(_wrist_relative(pred), _wrist_relative(gt)).mean() * MM)


def pa_mpjpe_hand(pred: torch.Tensor, gt: torch.Tensor) -> float:
    p, g = _wrist_relative(pred), _wrist_relative(gt)
    return float(_errors(procrustes_align(p, g), g).mean() * MM)


def bone_err(pred: torch.Tensor, gt: torch.Tensor) -> float:
    return float((segment_lengths(pred) - segment_lengths(gt)).abs().mean() * MM)


def _true_contact(gt: torch.Tensor) -> torch.Tensor:
    """(T, 4) whether each true ankle / toe keypoint touches the floor (below `CONTACT_HEIGHT_M`)."""
    threshold = torch.tensor(_FOOT_THRESHOLD, dtype=gt.dtype, device=gt.device)
    return gt[..., _FOOT, 2] < threshold


def foot_skate(pred: torch.Tensor, gt: torch.Tensor) -> float:
    """Mean horizontal displacement (mm per frame) of the predicted ankle and toe keypoints
    over the frame pairs in which the *true* keypoint is in floor contact in both frames:
    a planted foot should not move. NaN when the true feet never touch the floor.
    pred, gt: (T, 56, 3).

    Contact comes from the truth, so a prediction whose feet float above the floor is
    measured too (see `foot_height_err` for how far above)."""
    contact = _true_contact(gt)
    both = contact[1:] & contact[:-1]
    if not both.any():
        return math.nan
    feet = pred[..., _FOOT, :]
    step = (feet[1:, :, :2] - feet[:-1, :, :2]).norm(dim=-1)
    return float(step[both].mean() * MM)


def foot_height_err(pred: torch.Tensor, gt: torch.Tensor) -> float:
    """Mean |predicted - true| height (mm) of the ankle and toe keypoints in the frames in
    which the true keypoint touches the floor; NaN when it never does. (T, 56, 3)."""
    contact = _true_contact(gt)
    if not contact.any():
        return math.nan
    return float((pred[..., _FOOT, 2] - gt[..., _FOOT, 2]).abs()[contact].mean() * MM)


def all_metrics(pred: torch.Tensor, gt: torch.Tensor) -> dict[str, float]:
    """Every metric between two (T, 56, 3) sequences, keyed as in `rewind evaluate --json`."""
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {tuple(pred.shape)} and ground truth {tuple(gt.shape)} differ in shape")
    return {
        "mpjpe_body": mpjpe_body(pred, gt),
        "pa_mpjpe_body": pa_mpjpe_body(pred, gt),
        "mpjpe_hand": mpjpe_hand(pred, gt),
        "pa_mpjpe_hand": pa_mpjpe_hand(pred, gt),
        "bone_err": bone_err(pred, gt),
        "foot_skate": foot_skate(pred, gt),
        "foot_height_err": foot_height_err(pred, gt),
    }


def checked_metrics(pred: torch.Tensor, gt: torch.Tensor) -> tuple[dict[str, float | None], dict[str, str]]:
    """`all_metrics`, with None for each metric that cannot be computed, and why (keyed alike)."""
    metrics = all_metrics(pred, gt)
    reasons = {}
    if bool((_wrist_relative(pred).norm(dim=-1) < _COLLAPSED_HAND_M).all()):
        # Bone Err. spans the 40 finger bones too
        reasons = {"mpjpe_hand": NO_FINGERS, "pa_mpjpe_hand": NO_FINGERS, "bone_err": NO_FINGERS}
    if not bool(_true_contact(gt).any()):
        reasons |= {"foot_skate": NO_CONTACT, "foot_height_err": NO_CONTACT}
    for key, value in metrics.items():
        if key not in reasons and not math.isfinite(value):
            reasons[key] = "not finite: the keypoints are degenerate (e.g. coincide)"
    return {k: None if k in reasons else v for k, v in metrics.items()}, reasons
