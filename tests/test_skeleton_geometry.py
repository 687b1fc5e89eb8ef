"""Rotation geometry shared by the motion sources."""

import numpy as np
from scipy.spatial.transform import Rotation

from synth.skeleton_geometry import frame, interpolate_frames, smallest_rotation


def test_interpolation_goes_along_the_shortest_arc_and_copies_still_joints():
    turning = Rotation.from_rotvec([[0, 0, 0.2], [0, 0, 1.0]]).as_matrix()
    rotations = np.stack([turning, np.stack([np.eye(3)] * 2)], axis=1)  # (T=2, J=2): one turning, one still
    out = interpolate_frames(rotations, np.array([0, 0]), np.array([1, 1]), np.array([0.0, 0.25]))
    np.testing.assert_array_equal(out[0], rotations[0])  # w = 0: the frame itself
    np.testing.assert_allclose(Rotation.from_matrix(out[1, 0]).as_rotvec(), [0, 0, 0.4], atol=1e-12)
    np.testing.assert_array_equal(out[:, 1], np.eye(3)[None].repeat(2, 0))


def test_a_frame_of_parallel_directions_is_none():
    assert frame(np.array([0.0, 0, 1]), np.array([0.0, 0, 2])) is None
    assert frame(np.zeros(3), np.array([1.0, 0, 0])) is None
    np.testing.assert_allclose(frame(np.array([0.0, 0, 2]), np.array([1.0, 0, 0.5])), np.eye(3), atol=1e-12)


def test_the_smallest_rotation_turns_one_direction_onto_another_even_when_opposite():
    for a, b in (([1.0, 0, 0], [0, 1.0, 0]), ([0, 0, 1.0], [0, 0, -1.0])):
        np.testing.assert_allclose(smallest_rotation(np.array(a), np.array(b)) @ a, b, atol=1e-12)
