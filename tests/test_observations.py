"""What the head-mounted cameras see of the body."""

import numpy as np
import pytest
import torch

from body import skeleton
from synth.observations import DetectorNoise, capsule_occlusion, observe
from synth.rig import default_rig, device_poses

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def standing(anny_body):
    with torch.no_grad():
        out = anny_body(anny_body.default_shape(), with_vertices=False)
    return out.keypoints.double().numpy(), out.head_pose.double().numpy()


def test_the_rig_sees_the_whole_standing_body_but_the_head_behind_it(standing):
    keypoints, head = standing
    rig = default_rig()
    uv, valid = rig.project_world(keypoints, rig.camera_poses(device_poses(head)))
    head_index = skeleton.INDEX["head"]
    assert valid[..., :head_index].all() and valid[..., head_index + 1 :].all()
    assert not valid[..., head_index].any(), "the skull base lies behind the forward-mounted cameras"


def test_the_cameras_sit_in_front_of_the_forehead_looking_down(standing):
    _, head = standing
    device = device_poses(head)[0]
    assert device[1, 3] < head[0, 1, 3] - 0.1  # in front (-Y)
    assert device[2, 3] > head[0, 2, 3]  # above the head joint
    assert device[2, 2] < -0.9  # optical axis points down


def test_a_keypoint_behind_the_torso_is_hidden_though_in_view(standing):
    keypoints, _ = standing
    i = skeleton.INDEX
    # a camera behind the body at chest height, looking at its back
    camera = keypoints[0, i["neck"]] + np.array([0.0, 0.8, -0.2])
    hidden = keypoints.copy()
    hidden[0, i["left_wrist"]] = keypoints[0, i["neck"]] + np.array([0.0, -0.25, -0.25])  # hand in front of the chest
    occluded = capsule_occlusion(camera[None, None], hidden, 1.84)[0, 0]
    assert occluded[i["left_wrist"]]
    assert not occluded[i["head"]] and not occluded[i["left_shoulder"]] and not occluded[i["right_shoulder"]]


def test_detections_drop_hidden_keypoints_more_often_and_lower_their_confidence(standing):
    keypoints, head = standing
    rig = default_rig()
    poses = np.repeat(rig.camera_poses(device_poses(head)), 400, axis=0)
    kp = np.repeat(keypoints, 400, axis=0)
    occluded = np.zeros((400, 2, 56), dtype=bool)
    occluded[:, :, :8] = True
    out = observe(rig, poses, kp, 1.84, DetectorNoise(), np.random.default_rng(0), occluded)
    conf = out["detections"][..., 2]
    assert (conf[:, :, :8] == 0).mean() > 3 * (conf[:, :, 8:] == 0).mean()
    assert conf[:, :, :8][conf[:, :, :8] > 0].mean() < conf[:, :, 8:][conf[:, :, 8:] > 0].mean() - 0.3
    err = np.linalg.norm(out["detections"][..., :2] - out["uv"], axis=-1)[conf > 0]
    assert 0.5 < np.median(err) < 10


def test_the_capsule_model_agrees_with_the_rendered_depth_test_on_most_keypoints(anny_body):
    from synth.identity import SyntheticIdentity
    from synth.simulate import simulate

    person = SyntheticIdentity.from_seed(4, anny_body)
    clip = simulate(anny_body, person, person.natural_motion(anny_body, 1.0, 0), 0, render=True)
    in_view, mesh_hidden = clip.observations["in_view"], clip.observations["occluded"]
    capsule_hidden = capsule_occlusion(clip.true_camera_poses[..., :3, 3], clip.keypoints, person.height_m)
    agreement = (capsule_hidden == mesh_hidden)[in_view].mean()
    assert agreement > 0.75
    assert 0.1 < mesh_hidden[in_view].mean() < 0.9, "the clip has both hidden and visible keypoints"
