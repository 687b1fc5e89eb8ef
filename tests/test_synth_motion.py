"""Procedural motion, style, fingers and grounding on the Anny body."""

import numpy as np
import pytest
import torch

from body import skeleton
from body.identity import canonicalize
from body.models.base import segment_lengths
from synth.fingers import add_fingers, flexion_axes
from synth.grounding import ground_motion, pose_sequence
from synth.motion import Motion
from synth.procedural import ProceduralConfig, procedural_motion
from synth.style import MotionStyle, apply_style, retime

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def motion(anny_body):
    return procedural_motion(anny_body.joint_names, seed=3, config=ProceduralConfig(seconds=8.0))


def test_procedural_motion_is_reproducible_from_its_seed(anny_body, motion):
    again = procedural_motion(anny_body.joint_names, seed=3, config=ProceduralConfig(seconds=8.0))
    other = procedural_motion(anny_body.joint_names, seed=4, config=ProceduralConfig(seconds=8.0))
    assert np.array_equal(again.rotations, motion.rotations)
    assert not np.allclose(other.rotations, motion.rotations)


def test_grounded_feet_touch_the_floor_without_sinking(anny_body, motion):
    grounded = ground_motion(anny_body, anny_body.default_shape(), motion, plant_horizontal=True)
    _, soles = pose_sequence(anny_body, anny_body.default_shape(), grounded, with_soles=True)
    lower = soles.min(axis=1)
    assert lower.max() < 0.02 and lower.min() > -0.01


def test_planted_feet_do_not_skate(anny_body, motion):
    grounded = ground_motion(anny_body, anny_body.default_shape(), motion, plant_horizontal=True)
    kp, soles = pose_sequence(anny_body, anny_body.default_shape(), grounded, with_soles=True)
    stance = np.argmin(soles, axis=1)[1:]
    ankles = kp[:, [skeleton.INDEX["left_ankle"], skeleton.INDEX["right_ankle"]], :2]
    slip = np.linalg.norm(ankles[1:, :] - ankles[:-1, :], axis=-1)[np.arange(len(stance)), stance]
    assert np.median(slip) < 1e-3  # metres per frame


def test_bone_lengths_stay_those_of_the_identity(anny_body, motion):
    shape = anny_body.sample_shape(11)
    styled = apply_style(motion, MotionStyle.random(np.random.default_rng(0)), anny_body.joint_names)
    kp = pose_sequence(anny_body, shape, styled)
    lengths = segment_lengths(torch.as_tensor(kp))
    assert float(lengths.std(dim=0).max()) < 1e-3
    assert torch.allclose(lengths.mean(0), anny_body.bone_lengths(shape)[0].double(), atol=1e-3)


def test_a_style_changes_the_posture_visibly(anny_body, motion):
    stooped = MotionStyle(spine_flexion=0.35, head_forward=0.3, knee_flex=0.2, elbow_carriage=0.5)
    base = canonicalize(pose_sequence(anny_body, anny_body.default_shape(), motion))
    styled = canonicalize(pose_sequence(anny_body, anny_body.default_shape(),
                                        apply_style(motion, stooped, anny_body.joint_names)))
    head = skeleton.INDEX["head"]
    # the stooped head sits lower and further forward (-Y) in every frame
    assert (styled[:, head, 2] < base[:, head, 2] - 0.02).all()
    assert (styled[:, head, 1] < base[:, head, 1] - 0.05).all()


def test_tempo_retimes_the_motion(motion):
    fast = retime(motion, 2.0)
    assert len(fast) == (len(motion) + 1) // 2
    assert np.allclose(fast.rotations[3], motion.rotations[6], atol=1e-9)


def test_curled_fingers_bring_the_tips_towards_the_palm(anny_body):
    frames = 4
    still = Motion(np.tile(np.eye(3), (frames, anny_body.num_joints, 1, 1)), np.zeros((frames, 3)))
    axes = flexion_axes(anny_body, anny_body.default_shape())
    curled = add_fingers(still, anny_body.joint_names, axes, np.random.default_rng(0), rest_curl=1.0)
    i = skeleton.INDEX

    def reach(motion):
        kp = pose_sequence(anny_body, anny_body.default_shape(), motion)
        return np.linalg.norm(kp[:, i["left_middle_tip"]] - kp[:, i["left_wrist"]], axis=-1)

    assert (reach(curled) < reach(still) - 0.02).all()
