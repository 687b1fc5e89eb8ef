"""The rasterizer on analytic scenes: coverage, depth and barycentrics under a pinhole
and under fisheye lenses, occlusion, culling, the low-resolution depth path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from body.cameras import EquidistantCamera, OCamCamera, PinholeCamera
from synth.raster import rasterize, rasterize_depth

PINHOLE = PinholeCamera(64, 64, 32.0, 32.0, 31.5, 31.5)
FISHEYES = [OCamCamera.from_fov(96, 96, math.radians(190)), EquidistantCamera.from_fov(96, 96, math.radians(190))]


def square(half: float, z: float, first_face: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A square |x|, |y| <= half in the plane z, facing a camera at the origin."""
    vertices = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return vertices, np.array([[0, 2, 1], [0, 3, 2]]) + first_face


def pixel_rays(camera, shape=None) -> np.ndarray:
    """(h, w, 3) rays through pixel centres of the camera (or of a scaled grid)."""
    h, w = shape or (camera.height, camera.width)
    u, v = np.meshgrid((np.arange(w) + 0.5) * camera.width / w - 0.5, (np.arange(h) + 0.5) * camera.height / h - 0.5)
    rays, _ = camera.unproject(np.stack([u, v], axis=-1))
    return rays


def box(half: float, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """A cube of side 2 half around the origin, tessellated into squares of side `cell`,
    every face wound to face the inside."""
    n = round(2 * half / cell)
    s = np.linspace(-half, half, n + 1)
    a, b = np.meshgrid(s, s, indexing="ij")
    a, b = a.reshape(-1), b.reshape(-1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    v00 = (i * (n + 1) + j).reshape(-1)
    quads = np.concatenate([np.stack([v00, v00 + n + 1, v00 + n + 2], 1), np.stack([v00, v00 + n + 2, v00 + 1], 1)])
    vertices, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.zeros((len(a), 3))
            p[:, axis] = sign * half
            p[:, (axis + 1) % 3], p[:, (axis + 2) % 3] = a, b
            # the (a, b) winding faces +axis: flip it on the positive side to face inwards
            f = quads if sign < 0 else quads[:, ::-1]
            faces.append(f + len(vertices) * len(p))
            vertices.append(p)
    return np.concatenate(vertices), np.concatenate(faces)


def test_pinhole_square_covers_its_pixels_at_the_analytic_depth():
    vertices, faces = square(0.5, 2.0)  # edges project onto pixel borders 23.5 and 39.5
    r = rasterize(PINHOLE, np.eye(4), vertices, faces)

    expected = np.zeros((64, 64), dtype=bool)
    expected[24:40, 24:40] = True
    np.testing.assert_array_equal(r.face >= 0, expected)
    u, v = np.meshgrid(np.arange(64), np.arange(64))
    analytic = 2.0 * np.sqrt(1 + ((u - 31.5) / 32) ** 2 + ((v - 31.5) / 32) ** 2)
    np.testing.assert_allclose(r.depth[expected], analytic[expected], rtol=1e-6)


def test_background_has_infinite_depth_and_no_face():
    vertices, faces = square(0.5, 2.0)
    r = rasterize(PINHOLE, np.eye(4), vertices, faces)

    background = np.ones((64, 64), dtype=bool)
    background[24:40, 24:40] = False
    assert np.all(np.isinf(r.depth[background]))
    assert np.all(r.face[background] == -1)
    assert np.all(r.bary[background] == 0)


@pytest.mark.parametrize("near_first", [True, False])
def test_nearer_square_occludes_the_farther_one(near_first):
    near, near_faces = square(0.1, 1.0)  # pixels 29..34
    far, far_faces = square(3.0, 3.0, first_face=4)  # fills the image
    parts = [(near, near_faces), (far, far_faces)] if near_first else [(far, far_faces - 4), (near, near_faces + 4)]
    vertices = np.concatenate([p[0] for p in parts])
    faces = np.concatenate([p[1] for p in parts])
    near_ids = (0, 1) if near_first else (2, 3)

    r = rasterize(PINHOLE, np.eye(4), vertices, faces)

    assert np.isin(r.face[29:35, 29:35], near_ids).all()
    assert r.depth[31, 31] == pytest.approx(1.0, abs=1e-3)
    assert not np.isin(r.face[10, 10], near_ids)
    assert r.depth[10, 10] == pytest.approx(3.0 * math.sqrt(1 + 2 * (21.5 / 32) ** 2), rel=1e-6)


def test_backfaces_are_culled_unless_asked_for():
    vertices, faces = square(0.5, 2.0)
    back = faces[:, ::-1]

    assert (rasterize(PINHOLE, np.eye(4), vertices, back).face == -1).all()
    assert (rasterize(PINHOLE, np.eye(4), vertices, back, cull_backfaces=False).face >= 0).sum() == 16 * 16


def test_barycentrics_locate_the_surface_point_on_the_pixel_ray():
    vertices = np.array([[-0.6, -0.4, 1.5], [0.7, -0.2, 2.5], [0.1, 0.6, 1.0]])
    faces = np.array([[0, 2, 1]])
    r = rasterize(PINHOLE, np.eye(4), vertices, faces)

    hit = r.face == 0
    assert hit.sum() > 100
    on_triangle = np.einsum("pk,kd->pd", r.bary[hit], vertices[faces[0]])
    on_ray = r.depth[hit, None] * pixel_rays(PINHOLE)[hit]
    np.testing.assert_allclose(on_triangle, on_ray, atol=1e-5)


def test_a_batch_of_poses_matches_separate_calls():
    vertices, faces = square(0.5, 2.0)
    shifted = np.eye(4)
    shifted[:3, 3] = [0.2, -0.1, 0.3]
    batch = rasterize(PINHOLE, np.stack([np.eye(4), shifted]), vertices, faces)

    for i, T in enumerate([np.eye(4), shifted]):
        single = rasterize(PINHOLE, T, vertices, faces)
        np.testing.assert_array_equal(batch.depth[i], single.depth)
        np.testing.assert_array_equal(batch.face[i], single.face)


@pytest.mark.parametrize("camera", FISHEYES, ids=lambda c: c.model)
def test_fisheye_patch_on_the_axis_has_its_distance_as_depth(camera):
    vertices, faces = square(0.1, 0.5)
    r = rasterize(camera, np.eye(4), vertices, faces)

    rays = pixel_rays(camera)
    x, y = 0.5 * rays[..., 0] / rays[..., 2], 0.5 * rays[..., 1] / rays[..., 2]
    inside = (np.abs(x) <= 0.1) & (np.abs(y) <= 0.1) & (rays[..., 2] > 0)
    covered = r.face >= 0
    assert (covered & inside).sum() / (covered | inside).sum() > 0.9  # straight edges vs curved images
    assert r.depth[47:49, 47:49] == pytest.approx(0.5, abs=2e-3)  # the pixels around the centre
    np.testing.assert_allclose(r.depth[covered], 0.5 / rays[covered, 2], rtol=1e-5)


@pytest.mark.parametrize("camera", FISHEYES, ids=lambda c: c.model)
def test_fisheye_inside_a_box_sees_it_at_every_pixel_of_its_image_circle(camera):
    vertices, faces = box(1.0, 0.1)
    r = rasterize(camera, np.eye(4), vertices, faces)

    rays = pixel_rays(camera)
    _, valid = camera.unproject(np.stack(np.meshgrid(np.arange(96.0), np.arange(96.0)), axis=-1))
    np.testing.assert_array_equal(r.face >= 0, valid)  # no cracks, and black outside the circle
    analytic = 1.0 / np.abs(rays).max(axis=-1)
    error = np.abs(r.depth[valid] - analytic[valid]) / analytic[valid]
    assert np.median(error) < 1e-5
    assert error.max() < 0.02  # pixels on the cube's edges may take the neighbouring plane


def test_depth_only_path_samples_a_coarser_grid_of_the_same_image():
    vertices, faces = square(0.5, 2.0)
    depth = rasterize_depth(PINHOLE, np.eye(4), vertices, faces, scale=0.5)

    assert depth.shape == (32, 32)
    # coarse pixel j is centred on camera pixel 2 j + 0.5; the square spans 23.5..39.5
    covered = np.isfinite(depth)
    expected = np.zeros((32, 32), dtype=bool)
    expected[12:20, 12:20] = True
    np.testing.assert_array_equal(covered, expected)
    rays = pixel_rays(PINHOLE, (32, 32))
    np.testing.assert_allclose(depth[covered], 2.0 / rays[covered, 2], rtol=1e-6)
