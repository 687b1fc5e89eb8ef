"""BVH motion retargeted onto synthetic identities."""

import numpy as np
import pytest
import torch
from bvh_fixtures import humanoid, manipnet_hand, write_bvh
from conftest import shared_data_dir
from test_joint_map import SCHEMES

from body import skeleton
from body.models.base import segment_lengths
from synth.bvh import read_bvh
from synth.grounding import pose_sequence
from synth.hands import splice_hand
from synth.identity import SyntheticIdentity
from synth.joint_map import map_skeleton
from synth.retarget import file_motion, retarget

pytestmark = pytest.mark.slow
FRAMES = 90


def _walking_cmu(path, frames=FRAMES):
    """A CMU-named T-pose skeleton in cm taking strides: thighs and knees swing, arms
    lowered, hips travel forward (+Z in the file's Y-up world)."""
    joints = humanoid(SCHEMES["cmu"], scale=100.0)
    t = np.arange(frames) / 30.0
    phase = 2 * np.pi * t
    zeros = np.zeros(frames)

    def zxy(z=zeros, x=zeros, y=zeros):
        return np.stack([z, x, y], axis=1)

    motion = {
        "Hips": np.stack([zeros, 95 + 2 * np.cos(2 * phase), 110 * t, zeros, zeros, zeros], axis=1),
        "LeftUpLeg": zxy(x=-25 * np.sin(phase)),
        "RightUpLeg": zxy(x=25 * np.sin(phase)),
        "LeftLeg": zxy(x=30 * np.clip(np.sin(phase - 1), 0, None)),
        "RightLeg": zxy(x=30 * np.clip(-np.sin(phase - 1), 0, None)),
        "LeftArm": zxy(z=-75 + zeros),
        "RightArm": zxy(z=75 + zeros),
    }
    return write_bvh(path, joints, motion=motion)


@pytest.fixture(scope="module")
def people(anny_body):
    return [SyntheticIdentity.from_seed(seed, anny_body) for seed in (1, 2)]


def test_a_retargeted_clip_keeps_the_identitys_bone_lengths(anny_body, people, tmp_path):
    path = _walking_cmu(tmp_path / "walk.bvh")
    for person in people:
        motion = file_motion(anny_body, person, None, 0, path)
        lengths = segment_lengths(torch.as_tensor(pose_sequence(anny_body, person.shape_tensor(), motion)))
        assert float(lengths.std(dim=0).max()) < 1e-3
        assert torch.allclose(lengths.mean(0), anny_body.bone_lengths(person.shape_tensor())[0].double(), atol=1e-3)


def test_during_stance_the_lower_foot_stays_on_the_floor(anny_body, people, tmp_path):
    motion = file_motion(anny_body, people[0], None, 0, _walking_cmu(tmp_path / "walk.bvh"))
    _, soles = pose_sequence(anny_body, people[0].shape_tensor(), motion, with_soles=True)
    lower = soles.min(axis=1)
    assert lower.max() < 0.02 and lower.min() > -0.01


def test_the_root_path_is_scaled_by_leg_length(anny_body, people, tmp_path):
    bvh = read_bvh(_walking_cmu(tmp_path / "walk.bvh"))
    joint_map = map_skeleton(bvh.names, bvh.parents)
    short, tall = sorted(people, key=lambda p: p.height_m)
    travel = [np.linalg.norm(retarget(anny_body, p.shape_tensor(), bvh, joint_map).translation[-1, :2]) for p in (short, tall)]
    assert travel[1] > travel[0] * 1.01
    assert travel[0] == pytest.approx(1.1 * (FRAMES - 1) / 30.0, rel=0.25)  # the file's 1.1 m/s, rescaled


def test_the_bvh_rest_pose_is_reproduced_on_anny(anny_body, tmp_path):
    """The file's T-pose (arms horizontal) becomes a T-pose of the identity, facing -Y."""
    path = write_bvh(tmp_path / "tpose.bvh", humanoid(SCHEMES["cmu"], scale=100.0))
    bvh = read_bvh(path)
    motion = retarget(anny_body, anny_body.default_shape(), bvh, map_skeleton(bvh.names, bvh.parents))
    kp = pose_sequence(anny_body, anny_body.default_shape(), motion)[0]
    i = skeleton.INDEX
    arm = kp[i["left_wrist"]] - kp[i["left_shoulder"]]
    assert arm[0] > 0.4 and abs(arm[2]) < 0.03, arm
    assert kp[i["left_toe"], 1] < kp[i["left_ankle"], 1] - 0.05, "toes point forward (-Y)"


def test_a_captured_hand_drives_the_fingers_of_its_side(anny_body, people, tmp_path):
    frames = 20
    curl = np.linspace(0, 80, frames)[:, None] * np.array([[0.0, 0.0, 1.0]])  # flex about the knuckle line (Z)
    motion_values = {f"{f}_{j}": curl for f in ("INDEX", "MIDDLE", "RING", "PINKY") for j in ("PIP_FE", "DIP_FE")}
    hand = read_bvh(write_bvh(tmp_path / "grasp_leftHand.bvh", manipnet_hand(), motion=motion_values), unit="m")
    person = people[0]
    body_motion = person.natural_motion(anny_body, frames / 30.0, 3)
    spliced = splice_hand(anny_body, person.shape_tensor(), body_motion, hand, "left")
    before = pose_sequence(anny_body, person.shape_tensor(), body_motion)
    after = pose_sequence(anny_body, person.shape_tensor(), spliced)
    right = list(skeleton.RIGHT_FINGERS)
    assert np.allclose(after[:, right], before[:, right]) and np.allclose(after[:, :16], before[:, :16])
    i = skeleton.INDEX
    reach = np.linalg.norm(after[:, i["left_middle_tip"]] - after[:, i["left_middle_mcp"]], axis=-1)
    assert reach[-1] < reach[0] - 0.01, "the captured curl closes the finger"
    lengths = segment_lengths(torch.as_tensor(after))
    assert float(lengths.std(dim=0).max()) < 1e-3


@pytest.mark.realdata
def test_a_bandai_namco_walk_retargets_onto_an_identity(anny_body, people):
    path = shared_data_dir() / "mocap/bandai_namco_1/dataset-1_walk_normal_001.bvh.gz"
    if not path.is_file():
        pytest.skip(f"real mocap absent: {path}")
    motion = file_motion(anny_body, people[0], None, 0, path)
    kp, soles = pose_sequence(anny_body, people[0].shape_tensor(), motion, with_soles=True)
    assert np.linalg.norm(kp[-1, 0, :2] - kp[0, 0, :2]) > 3.0  # walked several metres
    assert soles.min(axis=1).max() < 0.02 and soles.min() > -0.01
    assert float(segment_lengths(torch.as_tensor(kp)).std(dim=0).max()) < 1e-3
