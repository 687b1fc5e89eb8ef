"""The training-time corruptions that stand in for upstream errors."""

import math

import torch

from body import skeleton
from body.identity import canonicalize
from tracker.augment import enrolment_like, offset_upper


def _exemplars(b: int = 3, n: int = 10) -> torch.Tensor:
    """(b, n, 56, 3) canonical random poses."""
    return canonicalize(torch.randn(b, n, skeleton.NUM_KEYPOINTS, 3, generator=torch.Generator().manual_seed(0),
                                    dtype=torch.float64) * 0.3)


def test_an_upper_body_offset_is_one_per_window_and_keypoint_not_a_jitter_over_frames():
    upper = torch.zeros(2, 5, 8, 3)
    moved = offset_upper(upper, 0.03, torch.Generator().manual_seed(0))
    assert torch.all(moved.std(dim=1) == 0) and float(moved.abs().max()) > 0


def test_enrolment_like_exemplars_are_unchanged_without_noise_and_canonical_with_it():
    exemplars = _exemplars()
    assert torch.allclose(enrolment_like(exemplars, 0.0, 0.0, 0.0), exemplars, atol=1e-12)
    noisy = enrolment_like(exemplars, 0.03, math.radians(6), 0.1, torch.Generator().manual_seed(1))
    assert noisy.shape == exemplars.shape and not torch.allclose(noisy, exemplars)
    assert torch.allclose(canonicalize(noisy), noisy, atol=1e-9)


def test_an_enrolment_like_hand_moves_with_its_wrist_and_keeps_its_shape():
    exemplars = _exemplars()
    noisy = enrolment_like(exemplars, 0.05, 0.0, 0.0, torch.Generator().manual_seed(2))
    for hand in skeleton.HANDS:
        wrist, fingers = hand[0], list(hand[1:])
        reach = (exemplars[..., fingers, :] - exemplars[..., [wrist], :]).norm(dim=-1)
        assert torch.allclose((noisy[..., fingers, :] - noisy[..., [wrist], :]).norm(dim=-1), reach, atol=1e-9)
    assert not torch.allclose(noisy[..., :16, :], exemplars[..., :16, :], atol=1e-3)


def test_a_swapped_exemplar_is_another_pose_of_the_batch():
    exemplars = _exemplars()
    swapped = enrolment_like(exemplars, 0.0, 0.0, 1.0, torch.Generator().manual_seed(3)).reshape(-1, 56, 3)
    flat = exemplars.reshape(-1, 56, 3)
    nearest = torch.cdist(swapped.flatten(1), flat.flatten(1)).min(dim=1).values
    assert float(nearest.max()) < 1e-6
    assert not torch.allclose(swapped, flat)  # some landed on other poses than their own
