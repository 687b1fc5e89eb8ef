"""Shaded renders of the Anny body and keypoint visibility with self-occlusion."""

from __future__ import annotations

import math

import numpy as np
import pytest
import roma
import torch

from body import skeleton
from body.cameras import OCamCamera, PinholeCamera, StereoRig
from synth.raster import rasterize_depth
from synth.render import SHIRT, SKIN, Appearance, BodySurface, Scene, render_sequence, render_stereo, render_view
from synth.visibility import keypoint_occlusion, keypoint_visibility, stereo_keypoint_visibility

pytestmark = pytest.mark.slow

PINHOLE = PinholeCamera(128, 128, 110.0, 110.0, 63.5, 63.5)
FISHEYE = OCamCamera.from_fov(128, 128, math.radians(190))
RIG = StereoRig.symmetric(FISHEYE, FISHEYE, baseline=0.1)
# The right arm bent so that the hand rests in front of the belly (rotation vectors of
# Anny's upperarm01.R and lowerarm01.R; wrist about 10 cm in front of the belly).
HAND_ON_BELLY = {"upperarm01.R": (-0.11, -0.75, 0.38), "lowerarm01.R": (0.19, -0.22, 0.1)}


def look_at(position, target) -> np.ndarray:
    """(4, 4) camera-to-world pose of a camera at `position` looking at `target`, upright."""
    z = np.subtract(target, position, dtype=float)
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, -1.0], z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = position
    return T


def head_mounted(head: np.ndarray, pitch_deg: float = 50.0) -> np.ndarray:
    """(4, 4) device pose ~10 cm in front of the forehead of a body facing -Y, pitched down."""
    p = math.radians(pitch_deg)
    T = np.eye(4)
    T[:3, :3] = np.array([[-1.0, 0.0, 0.0], [0.0, math.sin(p), -math.cos(p)], [0.0, -math.cos(p), -math.sin(p)]]).T
    T[:3, 3] = head + np.array([0.0, -0.21, 0.12])
    return T


@pytest.fixture(scope="module")
def surface(anny_body) -> BodySurface:
    return BodySurface.from_anny(anny_body)


@pytest.fixture(scope="module")
def rest(anny_body):
    with torch.no_grad():
        out = anny_body(anny_body.default_shape())
    return out.vertices[0].double().numpy(), out.keypoints[0].double().numpy()


@pytest.fixture(scope="module")
def hand_on_belly(anny_body):
    pose = anny_body.identity_pose(1).clone()
    for bone, rotvec in HAND_ON_BELLY.items():
        pose[0, anny_body.joint_names.index(bone)] = roma.rotvec_to_rotmat(torch.tensor(rotvec))
    with torch.no_grad():
        out = anny_body(anny_body.default_shape(), pose)
    return out.vertices[0].double().numpy(), out.keypoints[0].double().numpy()


def status(anny_body, body, camera_position) -> dict[str, str]:
    """Keypoint name -> "visible", "occluded" or "out of view" from a pinhole at
    `camera_position` looking at the body's middle."""
    vertices, keypoints = body
    T = look_at(camera_position, (0.0, 0.0, 1.0))
    depth = rasterize_depth(PINHOLE, T, vertices, anny_body.faces, scale=0.5)
    in_view, occluded = keypoint_occlusion(PINHOLE, T, keypoints, depth)
    labels = np.where(occluded, "occluded", np.where(in_view, "visible", "out of view"))
    return dict(zip(skeleton.KEYPOINT_NAMES, labels.tolist()))


def test_hand_in_front_of_the_belly_is_hidden_from_behind(anny_body, hand_on_belly):
    from_behind = status(anny_body, hand_on_belly, (0.0, 2.0, 1.1))

    assert from_behind["right_wrist"] == "occluded"
    assert from_behind["right_middle_tip"] == "occluded"


def test_keypoints_in_plain_view_are_visible(anny_body, hand_on_belly):
    from_behind = status(anny_body, hand_on_belly, (0.0, 2.0, 1.1))
    from_front = status(anny_body, hand_on_belly, (0.0, -2.0, 1.1))

    assert from_front["right_wrist"] == "visible"
    for name in ("head", "left_shoulder", "left_elbow", "left_wrist", "left_hip", "left_knee", "left_ankle"):
        assert from_behind[name] == "visible", name


def test_keypoints_outside_the_field_of_view_are_not_visible(anny_body, rest):
    vertices, keypoints = rest
    T = look_at((0.0, -2.0, 1.0), (0.0, -4.0, 1.0))  # facing away from the body
    depth = rasterize_depth(PINHOLE, T, vertices, anny_body.faces, scale=0.5)

    assert not keypoint_visibility(PINHOLE, T, keypoints, depth).any()


def test_stereo_visibility_is_per_view_visibility(anny_body, rest):
    vertices, keypoints = rest
    T = RIG.camera_poses(head_mounted(keypoints[0]))
    both = stereo_keypoint_visibility(RIG, T, keypoints, vertices, anny_body.faces)

    assert both.shape == (2, skeleton.NUM_KEYPOINTS)
    for i in range(2):
        depth = rasterize_depth(FISHEYE, T[i], vertices, anny_body.faces, scale=0.5)
        np.testing.assert_array_equal(both[i], keypoint_visibility(FISHEYE, T[i], keypoints, depth))
    assert both[:, skeleton.INDEX["left_toe"]].all()  # in plain view below the head


def test_fisheye_render_is_black_outside_the_image_circle(surface, rest):
    vertices, keypoints = rest
    left, _ = render_stereo(RIG, RIG.camera_poses(head_mounted(keypoints[0])), vertices, surface,
                            Appearance.random(0), Scene.random(0))

    u, v = np.meshgrid(np.arange(128.0), np.arange(128.0))
    _, in_circle = FISHEYE.unproject(np.stack([u, v], axis=-1))
    assert left.image.shape == (128, 128, 3) and left.image.dtype == np.uint8
    assert (left.image[~in_circle] == 0).all()
    assert (left.image[in_circle].max(axis=-1) > 0).mean() > 0.99  # the room fills the circle


def test_body_pixels_are_shaded_identity_colours(surface, rest):
    vertices, keypoints = rest
    appearance, scene = Appearance.random(1), Scene.random(1)
    view = render_view(FISHEYE, RIG.camera_poses(head_mounted(keypoints[0]))[0], vertices, surface,
                       appearance, scene)

    assert view.body_mask.mean() > 0.05
    pixels = view.image[view.body_mask] / 255.0  # (P, 3)
    colours = appearance.part_colours()  # (parts, 3)
    # each pixel is some part's colour times a light intensity in [ambient, ambient + diffuse]
    k = np.clip(pixels @ colours.T / (colours**2).sum(-1), scene.ambient, scene.ambient + scene.diffuse)
    error = np.abs(pixels[:, None, :] - k[..., None] * colours[None]).max(axis=-1)  # (P, parts)
    assert (error.min(axis=1) <= 2.5 / 255).all()
    best = error.argmin(axis=1)
    assert (best == SHIRT).mean() > 0.2 and (best == SKIN).mean() > 0.05  # chest, arms and hands
    assert np.isfinite(view.depth[view.body_mask]).all()


def test_renders_are_reproducible_for_the_same_seeds(surface, rest):
    vertices, keypoints = rest
    T = RIG.camera_poses(head_mounted(keypoints[0]))

    first = render_stereo(RIG, T, vertices, surface, Appearance.random(7), Scene.random(3))
    again = render_stereo(RIG, T, vertices, surface, Appearance.random(7), Scene.random(3))
    other = render_stereo(RIG, T, vertices, surface, Appearance.random(8), Scene.random(3))

    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.image, b.image)
        np.testing.assert_array_equal(a.depth, b.depth)
    assert not np.array_equal(first[0].image, other[0].image)


def test_a_rendered_sequence_holds_bgr_frames_and_their_occlusion(surface, rest, hand_on_belly):
    frames = [rest, hand_on_belly]
    vertices = np.stack([f[0] for f in frames])
    keypoints = np.stack([f[1] for f in frames])
    T = np.stack([RIG.camera_poses(head_mounted(k[0])) for k in keypoints])  # (2, 2, 4, 4)
    appearance, scene = Appearance.random(2), Scene.random(2)

    images, occluded = render_sequence(RIG, T, vertices, surface, keypoints, appearance, scene)

    assert images["left"].shape == images["right"].shape == (2, 128, 128, 3)
    assert occluded.shape == (2, 2, skeleton.NUM_KEYPOINTS)
    for t in range(2):
        views = render_stereo(RIG, T[t], vertices[t], surface, appearance, scene)
        for i, name in enumerate(("left", "right")):
            np.testing.assert_array_equal(images[name][t], views[i].image[..., ::-1])
            _, expected = keypoint_occlusion(RIG.cameras[i], T[t, i], keypoints[t], views[i].depth)
            np.testing.assert_array_equal(occluded[t, i], expected)
    assert occluded[:, :, skeleton.INDEX["neck"]].all()  # under the chin, seen from the forehead


def test_appearance_and_scene_are_seeded():
    assert Appearance.random(5) == Appearance.random(5)
    assert Appearance.random(5) != Appearance.random(6)
    np.testing.assert_array_equal(Scene.random(5).floor_texture, Scene.random(5).floor_texture)
    assert Scene.random(5).light_direction != Scene.random(6).light_direction
