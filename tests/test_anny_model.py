"""The embedded Anny body model behind the BodyModel interface."""

import pytest
import roma
import torch

from body import skeleton

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def shapes(anny_body):
    g = torch.Generator().manual_seed(0)
    return torch.rand(6, 6, generator=g)


@pytest.fixture(scope="module")
def poses(anny_body):
    g = torch.Generator().manual_seed(1)
    return roma.rotvec_to_rotmat(0.25 * torch.randn(6, anny_body.num_joints, 3, generator=g))


def test_rest_pose_stands_on_the_floor_facing_minus_y(anny_body, shapes):
    v = anny_body.rest_vertices(shapes)
    assert torch.allclose(v[..., 2].amin(dim=1), torch.zeros(len(shapes)), atol=1e-5)
    kp = anny_body.rest_keypoints(shapes)
    i = skeleton.INDEX
    assert (kp[:, i["head"], 2] > kp[:, i["left_hip"], 2]).all()
    assert (kp[:, i["left_hip"], 0] > kp[:, i["right_hip"], 0]).all(), "left is +X"
    assert (kp[:, i["left_toe"], 1] < kp[:, i["left_ankle"], 1]).all(), "toes point to -Y"


def test_joints_only_path_matches_the_full_mesh_path(anny_body, shapes, poses):
    fast = anny_body(shapes, poses, with_vertices=False)
    full = anny_body(shapes, poses)
    assert fast.vertices is None and full.vertices.shape == (6, 13718, 3)
    assert torch.allclose(fast.keypoints, full.keypoints, atol=1e-5)


def test_standing_height_from_landmarks_equals_the_full_mesh_extent(anny_body, shapes):
    z = anny_body.rest_vertices(shapes)[..., 2]
    assert torch.allclose(anny_body.standing_height(shapes), z.amax(1) - z.amin(1), atol=1e-6)


@pytest.mark.parametrize("height", [1.50, 1.75, 1.98])
@pytest.mark.parametrize("gender", [0.0, 1.0])
def test_an_identity_of_a_given_height_is_exact(anny_body, height, gender):
    shape = anny_body.shape_for_height(height, anny_body.shape_from_phenotype(gender=gender))
    assert float(anny_body.standing_height(shape)) == pytest.approx(height, abs=1e-4)


def test_unreachable_height_is_a_clear_error(anny_body):
    with pytest.raises(ValueError, match="outside what the anny body reaches"):
        anny_body.shape_for_height(2.9)


def test_translation_moves_every_keypoint_by_that_vector(anny_body, shapes, poses):
    t = torch.tensor([[0.5, -1.0, 0.2]])
    a = anny_body.keypoints(shapes, poses)
    b = anny_body.keypoints(shapes, poses, t.expand(6, 3))
    assert torch.allclose(b - a, t.expand(6, 3)[:, None].expand_as(a), atol=1e-5)


def test_bone_lengths_do_not_change_when_a_limb_bends(anny_body):
    shape = anny_body.default_shape()
    pose = anny_body.identity_pose(3)
    for b, angle in (("lowerarm01.L", 1.2), ("lowerleg01.R", -1.0), ("finger2-2.L", 0.9)):
        axis = torch.tensor([angle, 0.0, 0.0])
        pose[1:, anny_body.joint_names.index(b)] = roma.rotvec_to_rotmat(axis)
    lengths = anny_body.keypoints(shape, pose)
    from body.models.base import segment_lengths

    rest = anny_body.bone_lengths(shape)
    assert torch.allclose(segment_lengths(lengths), rest.expand(3, -1), atol=1e-5)
    assert not torch.allclose(lengths[0], lengths[1], atol=1e-2), "the pose did change the keypoints"


def test_fingertips_lie_beyond_their_distal_joints(anny_body):
    kp = anny_body.rest_keypoints(anny_body.default_shape())[0]
    for side in ("left", "right"):
        for finger, last in (("thumb", "ip"), ("index", "dip"), ("pinky", "dip")):
            tip, dip, mid = (kp[skeleton.INDEX[f"{side}_{finger}_{j}"]] for j in ("tip", last, "pip" if last == "dip" else "mcp"))
            assert torch.dot(tip - dip, dip - mid) > 0
            assert 0.005 < float((tip - dip).norm()) < 0.04


def test_the_average_body_is_left_right_symmetric(anny_body):
    kp = anny_body.rest_keypoints(anny_body.default_shape())[0]
    mirrored = kp[list(skeleton.MIRROR)] * torch.tensor([-1.0, 1.0, 1.0])
    assert torch.allclose(kp, mirrored, atol=2e-3)


def test_a_batch_of_one_shape_broadcasts_against_many_poses(anny_body, poses):
    one = anny_body.keypoints(anny_body.default_shape(), poses)
    many = anny_body.keypoints(anny_body.default_shape(6), poses)
    assert one.shape == (6, 56, 3) and torch.allclose(one, many, atol=1e-6)


def test_keypoints_are_differentiable_in_shape_and_pose(anny_body):
    shape = anny_body.default_shape().requires_grad_()
    rotvec = torch.zeros(1, anny_body.num_joints, 3, requires_grad=True)
    anny_body.keypoints(shape, roma.rotvec_to_rotmat(rotvec)).sum().backward()
    assert shape.grad.abs().sum() > 0 and torch.isfinite(shape.grad).all()
    assert rotvec.grad.abs().sum() > 0 and torch.isfinite(rotvec.grad).all()


def test_output_is_float32(anny_body):
    out = anny_body(anny_body.default_shape())
    assert out.keypoints.dtype == torch.float32 and out.vertices.dtype == torch.float32


@pytest.mark.parametrize("n_shapes", [1, 6])
def test_the_kinematics_match_annys_own(anny_body, shapes, poses, n_shapes):
    rest = anny_body._rest_bones(anny_body._shape_coeffs(shapes[:n_shapes]))
    delta = torch.zeros(len(poses), anny_body.num_joints, 4, 4)
    delta[..., :3, :3], delta[..., 3, 3] = poses, 1.0
    theirs = anny_body.anny.get_bone_transforms(delta, rest.expand(len(poses), -1, -1, -1))
    ours = anny_body._kinematics(rest, poses)
    for a, b in zip(ours, theirs):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=0)
