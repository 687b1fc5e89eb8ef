"""Training-time corruptions of a model's conditions: stand-ins for the errors that the
components upstream of the tracker make at run time (the body model's upper body for the
hand model, enrolment's exemplars for an exemplar-conditioned model)."""

from __future__ import annotations

import torch

from body import skeleton
from body.identity import canonicalize

# the body keypoint whose error each keypoint carries: its own, or a finger its wrist's
CARRIER = (list(skeleton.BODY) + [skeleton.INDEX["left_wrist"]] * skeleton.NUM_FINGER
           + [skeleton.INDEX["right_wrist"]] * skeleton.NUM_FINGER)


def offset_upper(upper: torch.Tensor, sigma_m: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """(B, T, 8, 3) upper body plus one Gaussian offset of std `sigma_m` per window and
    keypoint: the body model's errors, which persist over frames, not a per-frame jitter."""
    return upper + torch.randn(upper.shape[0], 1, *upper.shape[2:], generator=generator) * sigma_m


def enrolment_like(exemplars: torch.Tensor, sigma_m: float, rotation_rad: float, swap: float,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """(B, N, 56, 3) canonical exemplars as enrolment gives them, canonical again: a
    `swap` share of them replaced by another pose of the batch (a fit that settled on another
    posture); each turned about its root by a rotation vector of std `rotation_rad` per axis
    (the lean a monocular fit gets wrong, which moves every keypoint together); and every
    body keypoint off by a Gaussian of std `sigma_m` per axis (the limbs' own errors), the
    fingers by their wrist's (a fitted hand stays a hand)."""
    b, n = exemplars.shape[:2]
    flat = exemplars.reshape(b * n, *exemplars.shape[2:])
    swapped = torch.rand(b * n, generator=generator) < swap
    other = torch.randint(0, b * n, (b * n,), generator=generator)
    flat = torch.where(swapped[:, None, None], flat[other], flat)
    turn = torch.linalg.matrix_exp(skew(torch.randn(b * n, 3, generator=generator, dtype=flat.dtype) * rotation_rad))
    offset = torch.randn(b * n, skeleton.NUM_BODY, 3, generator=generator, dtype=flat.dtype) * sigma_m
    flat = flat @ turn.transpose(-1, -2) + offset[:, CARRIER]
    return canonicalize(flat).reshape(exemplars.shape)


def skew(v: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (..., 3, 3) the cross-product matrix, whose exponential is the rotation by v."""
    zero = torch.zeros_like(v[..., 0])
    x, y, z = v.unbind(-1)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*v.shape, 3)
