"""The enrolment pose prior learnt from real motion capture, and the fit's 3D cue and
starting headings."""

import json
import math

import numpy as np
import pytest
import torch

from body import skeleton
from enroll.body_prior import PRIOR_DIR, BodyPrior, fit_mixture, posture_features, yaw_matrix


def _standing(anny_body, knee_deg: float = 0.0):
    """(1, 56, 3) the rest body, its left knee bent by `knee_deg` about the body's x axis
    (positive: the natural way)."""
    rotations = torch.eye(3).expand(1, anny_body.num_joints, 3, 3).clone()
    a = math.radians(knee_deg)
    bend = torch.tensor([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    rotations[0, anny_body.joint_names.index("lowerleg01.L")] = bend
    return anny_body(anny_body.default_shape(), rotations, with_vertices=False).keypoints


def test_the_shipped_prior_records_its_real_motion_sources_and_licence():
    meta = json.loads(str(np.load(PRIOR_DIR / "anny.npz")["meta"]))
    assert "Bandai Namco" in meta["sources"] and "non-commercial" in meta["licence"]
    assert meta["body_poses"] > 5000 and meta["hand_poses"] > 1000
    prior = BodyPrior.load(PRIOR_DIR / "anny.npz")
    assert prior.posture is not None and len(prior.posture.means) > 1


def test_posture_features_ignore_the_heading_and_see_a_lean(anny_body):
    keypoints = _standing(anny_body)
    turned = keypoints @ yaw_matrix(torch.tensor(1.1)).T
    assert posture_features(turned) == pytest.approx(posture_features(keypoints), abs=1e-5)
    tilt = torch.tensor([[1.0, 0, 0], [0, math.cos(0.5), -math.sin(0.5)], [0, math.sin(0.5), math.cos(0.5)]])
    assert (posture_features(keypoints @ tilt.T) - posture_features(keypoints)).abs().max() > 0.1


@pytest.mark.slow
def test_the_shipped_posture_mixture_finds_a_knee_bent_backwards_unlikely(anny_body):
    prior = BodyPrior.for_body(anny_body)
    nll = {k: float(prior.posture.negative_log_likelihood(posture_features(_standing(anny_body, k).double())))
           for k in (0.0, 30.0, -60.0)}
    # sign of a natural bend: the knee of the standing body moves forward (-Y) and the ankle back
    assert nll[-60.0] > nll[0.0] + 10 or nll[30.0] > nll[0.0] + 10
    natural = min(nll, key=nll.get)
    assert nll[natural] < max(nll.values()) - 10


def test_a_mixture_is_more_likely_at_its_data_than_away_from_it():
    rng = np.random.default_rng(0)
    data = np.concatenate([rng.normal(0, 0.1, (200, 4)), rng.normal(2, 0.1, (200, 4))])
    mixture = fit_mixture(data, components=2)
    nll = mixture.negative_log_likelihood(torch.tensor([[0.0] * 4, [2.0] * 4, [1.0] * 4], dtype=torch.float64))
    assert nll[2] > nll[0] + 10 and nll[2] > nll[1] + 10


def test_the_3d_cue_costs_nothing_for_the_same_pose_at_another_size_and_place():
    from enroll.fit import _cue_loss

    rng = np.random.default_rng(1)
    pose = torch.tensor(rng.normal(0, 0.3, (1, 16, 3)), dtype=torch.float32) + torch.tensor([0.0, 0.0, 3.0])
    cue = 0.8 * (pose - pose.mean(1, keepdim=True)) + 5.0
    weight = torch.ones(1, 16)
    assert float(_cue_loss(pose, cue, weight, torch.tensor([1000.0]), 40.0)) == pytest.approx(0.0, abs=1e-3)
    mirrored = cue.clone()
    mirrored[..., 2] = 2 * mirrored[..., 2].mean() - mirrored[..., 2]  # front and back swapped
    assert float(_cue_loss(pose, mirrored, weight, torch.tensor([1000.0]), 40.0)) > 100.0
    assert float(_cue_loss(pose, mirrored, torch.zeros(1, 16), torch.tensor([1000.0]), 40.0)) == 0.0


def test_missing_joints_do_not_decide_which_way_a_photo_faces():
    from enroll.fit import _initial_placement, _Problem

    class Body:  # what a problem needs of a body model, for a two-joint skeleton
        num_joints, shape_names, height_parameter = 2, ("height",), "height"

        def shape_for_height(self, height, shape):
            return shape

    prior = BodyPrior(np.zeros(1), np.ones(1), np.zeros((2, 3)), np.ones((2, 3)))
    problem = _Problem(Body(), torch.tensor([[500.0, 500.0, 320.0, 240.0]]), prior, 1.7)
    observed = torch.zeros(1, skeleton.NUM_KEYPOINTS, 3)
    i = skeleton.INDEX
    for name, u in (("left_shoulder", 400), ("left_hip", 400), ("right_hip", 300), ("neck", 350)):
        observed[0, i[name]] = torch.tensor([u, 200.0, 1.0])
    # the right shoulder is undetected (u = 0, score 0): left and right hips alone decide
    rest = torch.zeros(1, skeleton.NUM_KEYPOINTS, 3)
    rest[0, :, 2] = torch.linspace(0, 1.7, skeleton.NUM_KEYPOINTS)
    rest[0, :, 0] = torch.linspace(-0.2, 0.2, skeleton.NUM_KEYPOINTS)
    _initial_placement(problem, observed, rest, torch.zeros(1))
    assert float(problem.heading.detach()) == 0.0  # left of the person on the photo's right: facing the camera
    observed[0, i["right_hip"], 0] = 500.0
    _initial_placement(problem, observed, rest, torch.zeros(1))
    assert float(problem.heading.detach()) == pytest.approx(math.pi)
