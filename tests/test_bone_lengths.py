"""Holding the tracked body to the person's bone lengths."""

import numpy as np
import pytest
import torch

from body import skeleton
from body.identity import IdentityPrior, canonicalize
from synth.rig import default_rig
from tracker.bone_lengths import BONES, BoneHold, hold_bone_lengths, person_bone_lengths
from tracker.config import DenoiserConfig
from tracker.inference import Tracker
from tracker.networks import Denoiser

PARENTS, CHILDREN = (list(side) for side in zip(*BONES))


LENGTHS = torch.linspace(0.1, 0.5, len(BONES), dtype=torch.float64)


def _keypoints(seed: int = 0, lengths: torch.Tensor = LENGTHS) -> torch.Tensor:
    """(5, 56, 3) poses as a tracker predicts them: a body with bones of `lengths`, each joint
    then a couple of centimetres off."""
    rng = np.random.default_rng(seed)
    pose = torch.as_tensor(rng.normal(scale=0.4, size=(5, 56, 3)))
    for parent, child in BONES:  # parents first: each child placed at its bone's length
        direction = pose[:, child] - pose[:, parent]
        pose[:, child] = pose[:, parent] + direction / direction.norm(dim=-1, keepdim=True) * lengths[BONES.index((parent, child))]
    return pose + torch.as_tensor(rng.normal(scale=0.02, size=pose.shape))


def _lengths(keypoints) -> torch.Tensor:
    return (keypoints[..., CHILDREN, :] - keypoints[..., PARENTS, :]).norm(dim=-1)


def _prior() -> IdentityPrior:
    rng = np.random.default_rng(3)
    return IdentityPrior(1.7, "anny", tuple("abcdef"), tuple(rng.random(6)), rng.uniform(0.05, 0.4, 52),
                         canonicalize(rng.normal(scale=0.3, size=(10, 56, 3))))


def test_an_uncalibrated_hold_gives_every_body_bone_its_length():
    keypoints = _keypoints()
    assert (_lengths(keypoints) - LENGTHS).abs().max() > 0.02
    held = hold_bone_lengths(keypoints, LENGTHS)
    assert torch.allclose(_lengths(held), LENGTHS.expand(5, -1), atol=2e-4)


def test_a_softer_hold_stays_nearer_the_prediction():
    keypoints = _keypoints(2)
    errors = []
    for softness in (0.001, 0.03, 0.3):
        held = hold_bone_lengths(keypoints, LENGTHS, BoneHold(softness_m=softness))
        errors.append(((_lengths(held) - LENGTHS).abs().mean(), (held - keypoints).norm(dim=-1).mean()))
    assert errors[0][0] < errors[1][0] < errors[2][0]  # lengths ever less held...
    assert errors[0][1] > errors[1][1] > errors[2][1]  # ...and the joints ever less moved


def test_the_surer_joint_of_a_bone_moves_less():
    keypoints = _keypoints(4)
    head, neck = skeleton.INDEX["head"], skeleton.INDEX["neck"]  # a bone of its own: no other bone moves them
    lengths = _lengths(keypoints)[0].clone()
    lengths[BONES.index((neck, head))] += 0.05
    even = hold_bone_lengths(keypoints[:1], lengths)
    moved = (even - keypoints[:1]).norm(dim=-1)[0]
    assert torch.isclose(moved[head], moved[neck], rtol=1e-3)
    error = [0.03] * skeleton.NUM_BODY
    error[neck] = 0.01
    sure_neck = hold_bone_lengths(keypoints[:1], lengths, BoneHold(tuple(error)))
    moved = (sure_neck - keypoints[:1]).norm(dim=-1)[0]
    assert moved[neck] < moved[head] / 5


def test_the_fingers_move_with_their_wrists():
    keypoints = _keypoints(1)
    held = hold_bone_lengths(keypoints, LENGTHS)
    for wrist, fingers in (("left_wrist", skeleton.LEFT_FINGERS), ("right_wrist", skeleton.RIGHT_FINGERS)):
        w = skeleton.INDEX[wrist]
        assert torch.allclose(held[:, list(fingers)] - held[:, w, None], keypoints[:, list(fingers)] - keypoints[:, w, None])


def test_a_bone_hold_needs_an_error_per_body_joint():
    with pytest.raises(ValueError, match="16 positive joint errors"):
        BoneHold((0.03,) * 15)
    assert BoneHold.from_dict(BoneHold((0.02,) * 16, 0.01).to_dict()) == BoneHold((0.02,) * 16, 0.01)


def test_a_person_s_lengths_come_from_what_the_prior_reads():
    prior = _prior()
    expected = np.linalg.norm(prior.exemplars[:, CHILDREN] - prior.exemplars[:, PARENTS], axis=-1).mean(0)
    assert np.allclose(person_bone_lengths("exemplar", prior), expected)
    assert np.allclose(person_bone_lengths("bones", prior), prior.bone_lengths[: len(BONES)])
    with pytest.raises(ValueError, match="gives no bone lengths"):
        person_bone_lengths("height", prior)


def _tracker(prior: str, **kw) -> Tracker:
    torch.manual_seed(0)
    body = Denoiser(DenoiserConfig(part="body", dim=32, temporal_heads=2, window=4, prior=prior)).eval()
    return Tracker(body, None, default_rig(), body_steps=2, **kw)


def test_the_tracker_holds_its_output_to_the_person_only_when_asked_and_given_a_person():
    g = torch.Generator().manual_seed(3)
    detections = torch.rand(12, 2, 56, 3, generator=g) * torch.tensor([256.0, 256.0, 1.0])
    poses = torch.eye(4).repeat(12, 2, 1, 1)
    poses[:, :, 2, 3] = 1.7
    poses[:, 1, 0, 3] += 0.11
    prior = _prior()
    held = _tracker("exemplar", hold_bone_lengths=True)
    held.reset(prior)
    target = torch.as_tensor(person_bone_lengths("exemplar", prior))
    # an untrained model's bones are far off: to well within a millimetre, as the uncalibrated hold holds them
    assert torch.allclose(_lengths(held.run_offline(detections, poses).double()), target.expand(12, -1), atol=1e-3)
    plain = _tracker("exemplar")
    plain.reset(prior)
    assert not torch.allclose(_lengths(plain.run_offline(detections, poses).double()), target.expand(12, -1), atol=1e-2)
    held.reset(None)  # nobody in particular: nothing to hold to
    assert torch.allclose(held.run_offline(detections, poses), _tracker("exemplar").run_offline(detections, poses))


def test_holding_bone_lengths_is_refused_for_a_prior_that_gives_none():
    with pytest.raises(ValueError, match="holding bone lengths needs a body model whose prior gives them"):
        _tracker("height", hold_bone_lengths=True)


def test_the_tracker_holds_as_the_model_s_calibration_says():
    g = torch.Generator().manual_seed(5)
    detections = torch.rand(6, 2, 56, 3, generator=g) * torch.tensor([256.0, 256.0, 1.0])
    poses = torch.eye(4).repeat(6, 2, 1, 1)
    poses[:, :, 2, 3] = 1.7
    prior = _prior()
    target = torch.as_tensor(person_bone_lengths("exemplar", prior))
    errors = []
    for hold in (None, BoneHold(softness_m=0.1)):
        torch.manual_seed(0)
        body = Denoiser(DenoiserConfig(part="body", dim=32, temporal_heads=2, window=4, prior="exemplar")).eval()
        body.bone_hold = hold  # as `rewind calibrate-hold` stores it and load_checkpoint reads it
        tracker = Tracker(body, None, default_rig(), body_steps=2, hold_bone_lengths=True)
        tracker.reset(prior)
        errors.append((_lengths(tracker.run_offline(detections, poses).double()) - target).abs().mean())
    assert errors[0] < 1e-3 < 1e-2 < errors[1]
