"""The tracked body held to the person's own bone lengths.

A model conditioned on a person still predicts each frame's bones a little too long or too
short (the Bone Err. column). A profile knows those lengths, so the tracker may set each
body bone of its prediction to the person's length, keeping the bone's predicted direction:
outwards from the hips (whose width is set about their midpoint) and from the neck, each
child following its parent; every finger follows its wrist. The lengths come from what the
body model's prior reads: the mean over its exemplar poses (so an enrolled profile's
exemplars, not any other source, give them), or the bone-length prior itself.
"""

from __future__ import annotations

import numpy as np
import torch

from body import skeleton
from body.identity import IdentityPrior
from body.models.base import segment_lengths

# parent first: each bone's parent joint is placed before the bone is (the hips' width first)
BONES = skeleton.BODY_BONES  # (12,) (parent, child) index pairs
HIPS = (skeleton.INDEX["left_hip"], skeleton.INDEX["right_hip"])
PRIORS_WITH_LENGTHS = ("exemplar", "bones")
_FINGERS = ((skeleton.INDEX["left_wrist"], list(skeleton.LEFT_FINGERS)),
            (skeleton.INDEX["right_wrist"], list(skeleton.RIGHT_FINGERS)))


def person_bone_lengths(kind: str, prior: IdentityPrior) -> np.ndarray:
    """(12,) the body bone lengths (m) of BONES that a `kind` prior gives of this person."""
    if kind == "exemplar":
        return segment_lengths(torch.as_tensor(prior.exemplars), BONES).mean(dim=0).numpy()  # over (N, 56, 3)
    if kind == "bones":  # the profile's lengths follow skeleton.BONES, the body's first
        return np.asarray(prior.bone_lengths[: len(BONES)], dtype=np.float64)
    raise ValueError(f"a {kind!r} prior gives no bone lengths; only {PRIORS_WITH_LENGTHS} do")


def hold_bone_lengths(keypoints: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """(..., 56, 3) keypoints, (12,) lengths of BONES -> (..., 56, 3), each body bone of that
    length along its predicted direction; the fingers move with their wrists."""
    out = keypoints.clone()
    lengths = torch.as_tensor(lengths, dtype=keypoints.dtype, device=keypoints.device)
    for (parent, child), length in zip(BONES, lengths):
        direction = keypoints[..., child, :] - keypoints[..., parent, :]
        direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        if (parent, child) == HIPS:  # the pelvis keeps its centre
            centre = (keypoints[..., parent, :] + keypoints[..., child, :]) / 2
            out[..., parent, :] = centre - direction * length / 2
            out[..., child, :] = centre + direction * length / 2
        else:
            out[..., child, :] = out[..., parent, :] + direction * length
    for wrist, fingers in _FINGERS:
        out[..., fingers, :] = keypoints[..., fingers, :] + (out[..., wrist, :] - keypoints[..., wrist, :])[..., None, :]
    return out
