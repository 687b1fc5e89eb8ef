"""Holding the tracked body to the person's bone lengths."""

import numpy as np
import pytest
import torch

from body import skeleton
from body.identity import IdentityPrior, canonicalize
from synth.rig import default_rig
from tracker.bone_lengths import BONES, HIPS, hold_bone_lengths, person_bone_lengths
from tracker.config import DenoiserConfig
from tracker.inference import Tracker
from tracker.networks import Denoiser

PARENTS, CHILDREN = (list(side) for side in zip(*BONES))


def _keypoints(seed: int = 0) -> torch.Tensor:
    return torch.as_tensor(np.random.default_rng(seed).normal(scale=0.4, size=(5, 56, 3)))


def _lengths(keypoints) -> torch.Tensor:
    return (keypoints[..., CHILDREN, :] - keypoints[..., PARENTS, :]).norm(dim=-1)


def _prior() -> IdentityPrior:
    rng = np.random.default_rng(3)
    return IdentityPrior(1.7, "anny", tuple("abcdef"), tuple(rng.random(6)), rng.uniform(0.05, 0.4, 52),
                         canonicalize(rng.normal(scale=0.3, size=(10, 56, 3))))


def test_every_body_bone_takes_its_length_along_its_predicted_direction():
    keypoints, lengths = _keypoints(), torch.linspace(0.1, 0.5, len(BONES), dtype=torch.float64)
    held = hold_bone_lengths(keypoints, lengths)
    assert torch.allclose(_lengths(held), lengths.expand(5, -1))
    before = keypoints[..., CHILDREN, :] - keypoints[..., PARENTS, :]
    after = held[..., CHILDREN, :] - held[..., PARENTS, :]
    assert torch.allclose(torch.nn.functional.cosine_similarity(before, after, dim=-1), torch.ones(5, len(BONES), dtype=torch.float64))


def test_the_hips_keep_their_centre_and_the_fingers_move_with_their_wrists():
    keypoints = _keypoints(1)
    held = hold_bone_lengths(keypoints, torch.full((len(BONES),), 0.3, dtype=torch.float64))
    assert torch.allclose(held[:, list(HIPS)].mean(1), keypoints[:, list(HIPS)].mean(1))
    for wrist, fingers in (("left_wrist", skeleton.LEFT_FINGERS), ("right_wrist", skeleton.RIGHT_FINGERS)):
        w = skeleton.INDEX[wrist]
        assert torch.allclose(held[:, list(fingers)] - held[:, w, None], keypoints[:, list(fingers)] - keypoints[:, w, None])
    unmoved = [skeleton.INDEX[name] for name in ("neck", "left_shoulder", "right_shoulder")]
    assert torch.equal(held[:, unmoved], keypoints[:, unmoved])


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
    assert torch.allclose(_lengths(held.run_offline(detections, poses).double()), target.expand(12, -1), atol=1e-5)
    plain = _tracker("exemplar")
    plain.reset(prior)
    assert not torch.allclose(_lengths(plain.run_offline(detections, poses).double()), target.expand(12, -1), atol=1e-3)
    held.reset(None)  # nobody in particular: nothing to hold to
    assert torch.allclose(held.run_offline(detections, poses), _tracker("exemplar").run_offline(detections, poses))


def test_holding_bone_lengths_is_refused_for_a_prior_that_gives_none():
    with pytest.raises(ValueError, match="holding bone lengths needs a body model whose prior gives them"):
        _tracker("height", hold_bone_lengths=True)
