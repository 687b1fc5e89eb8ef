import numpy as np
import pytest
import roma
import torch

from body import skeleton
from body.models.base import segment_lengths
from tracker import metrics


@pytest.fixture
def gt(skeleton_sequence):
    return torch.as_tensor(skeleton_sequence)


def test_a_10_mm_offset_gives_mpjpe_10(gt):
    assert metrics.mpjpe_body(gt + torch.tensor([0.006, 0.0, 0.008], dtype=gt.dtype), gt) == pytest.approx(10.0, abs=1e-9)


def test_pa_mpjpe_of_a_rotated_scaled_translated_copy_is_zero(gt):
    r = roma.random_rotmat(len(gt), dtype=gt.dtype)
    moved = 1.3 * gt @ r.transpose(-1, -2) + torch.tensor([1.0, -2.0, 0.5], dtype=gt.dtype)
    assert metrics.pa_mpjpe_body(moved, gt) < 1e-9
    assert metrics.pa_mpjpe_hand(moved, gt) < 1e-9
    assert metrics.mpjpe_body(moved, gt) > 100


def test_moving_a_whole_hand_leaves_wrist_relative_hand_mpjpe_at_zero(gt):
    moved = gt.clone()
    moved[:, list(skeleton.LEFT_HAND)] += torch.tensor([0.2, 0.1, -0.05], dtype=gt.dtype)
    assert metrics.mpjpe_hand(moved, gt) == pytest.approx(0.0, abs=1e-9)
    assert metrics.mpjpe_body(moved, gt) > 0


def test_hand_mpjpe_averages_both_hands_over_their_21_keypoints(gt):
    moved = gt.clone()
    moved[:, skeleton.INDEX["left_index_tip"], 0] += 0.042  # one keypoint of 42 off by 42 mm
    assert metrics.mpjpe_hand(moved, gt) == pytest.approx(1.0)


def test_a_uniform_1_1_scale_gives_bone_err_of_a_tenth_of_the_mean_bone(gt):
    expected = 0.1 * float(segment_lengths(gt).mean()) * 1000
    assert metrics.bone_err(1.1 * gt, gt) == pytest.approx(expected, rel=1e-9)


def _walk(feet_slide_m_per_frame: float, feet_height_m: float = 0.02) -> torch.Tensor:
    t = 20
    kp = np.tile(np.linspace(0, 1.7, 56)[None, :, None], (t, 1, 3))
    kp[:, :, 0] += np.arange(t)[:, None] * 0.03  # the body moves on
    for i in skeleton.FEET:
        kp[:, i] = [0.1, 0.0, feet_height_m]
        kp[:, i, 0] += np.arange(t) * feet_slide_m_per_frame
    return torch.as_tensor(kp)


def test_predicted_feet_that_stay_planted_do_not_skate():
    assert metrics.foot_skate(_walk(0.0), _walk(0.0)) == 0.0


def test_feet_sliding_while_the_true_feet_are_planted_skate_by_their_displacement_per_frame():
    assert metrics.foot_skate(_walk(0.005), _walk(0.0)) == pytest.approx(5.0)


def test_floating_feet_are_measured_where_the_true_feet_touch_the_floor():
    floating = _walk(0.005, feet_height_m=0.3)
    assert metrics.foot_skate(floating, _walk(0.0)) == pytest.approx(5.0)
    assert metrics.foot_height_err(floating, _walk(0.0)) == pytest.approx(280.0)


def test_foot_metrics_are_undefined_when_the_true_feet_never_touch_the_floor():
    lifted = _walk(0.0, feet_height_m=0.3)
    values, reasons = metrics.checked_metrics(lifted, lifted)
    assert values["foot_skate"] is None and values["foot_height_err"] is None
    assert "never touch the floor" in reasons["foot_skate"]


def test_all_metrics_rejects_sequences_of_different_shapes(gt):
    with pytest.raises(ValueError, match="differ in shape"):
        metrics.all_metrics(gt[:5], gt)
