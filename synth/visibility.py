"""Keypoint visibility with self-occlusion, from a rendered depth map.

A keypoint is visible in a view when it projects inside the camera's valid image
(`CameraModel.project`: field of view, fisheye image circle) and nothing lies in front
of it: its distance from the camera is at most the rendered depth at its pixel plus a
tolerance.

The tolerance is needed because keypoints are joint centres inside the body: even in
plain view the surface over a joint is nearer than the joint, by an amount that depends
on the joint and on the viewing direction. Measured with this rasterizer on the default
Anny body in its rest pose, from 60 random viewpoints 1.8-2.5 m away (distance minus the
depth at the keypoint's pixel, unoccluded views): hip 6-16 cm, head 6-13 cm (the face lies
in front of it), shoulder 5-10 cm, knee 5-9 cm, elbow and wrist 3-7 cm (a wrist seen
through the base of the thumb), ankle 3-6 cm, ball of the foot 1-2 cm, finger joints about
1 cm; finger tips are surface vertices. `KEYPOINT_TOLERANCE_M` takes the upper end of each
range. An occluder in front adds its own thickness to the gap (a forearm about 7 cm, the
torso 20 cm or more), so it still hides the keypoint. One tolerance cannot serve every
joint: 5 cm would hide most hips and heads in plain view, 15 cm would miss a hand in front
of a wrist.

The depth is read at the keypoint's nearest pixel; `window` widens it to the minimum over
a neighbourhood, which also calls hidden a keypoint just beside an occluding edge.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from body import skeleton
from body.cameras import CameraModel, StereoRig
from synth.raster import as_float64, camera_points, one_torch_thread, rasterize_depth, to_grid

# How deep each keypoint lies under the surface it is seen through (m), by the last part
# of its name (see the module docstring).
_TOLERANCE_BY_JOINT = {
    "head": 0.14, "neck": 0.10, "shoulder": 0.10, "elbow": 0.07, "wrist": 0.07, "hip": 0.16,
    "knee": 0.10, "ankle": 0.07, "toe": 0.04,
    "cmc": 0.04, "mcp": 0.03, "pip": 0.02, "ip": 0.02, "dip": 0.02, "tip": 0.015,
}
KEYPOINT_TOLERANCE_M = np.array([_TOLERANCE_BY_JOINT[name.rsplit("_", 1)[-1]] for name in skeleton.KEYPOINT_NAMES])


def keypoint_visibility(camera: CameraModel, T_world_cam, keypoints_world, depth_map,
                        tolerance_m: float | np.ndarray | None = None, window: int = 0) -> np.ndarray:
    """(..., N) bool: each keypoint is in the field of view and not hidden.

    T_world_cam: (..., 4, 4) camera-to-world; keypoints_world: (..., N, 3); depth_map:
    (..., h, w) distances along the rays (inf: background), at the camera's resolution
    or a uniformly scaled one (`rasterize_depth`); batch axes broadcast.
    tolerance_m: scalar or (N,); default `KEYPOINT_TOLERANCE_M` (N must be 56).
    window: compare against the minimum depth over the (2 window + 1)^2 pixels around
    the keypoint's pixel instead of that pixel alone (stricter next to occluding edges).
    """
    in_view, occluded = keypoint_occlusion(camera, T_world_cam, keypoints_world, depth_map, tolerance_m, window)
    return in_view & ~occluded


def keypoint_occlusion(camera: CameraModel, T_world_cam, keypoints_world, depth_map,
                       tolerance_m: float | np.ndarray | None = None, window: int = 0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(in_view, occluded), both (..., N) bool: in the field of view, and in view but
    hidden by what the depth map saw. Arguments as for `keypoint_visibility`."""
    points = camera_points(T_world_cam, keypoints_world)
    if tolerance_m is None:
        if points.shape[-2] != skeleton.NUM_KEYPOINTS:
            raise ValueError(f"tolerance_m: needed for {points.shape[-2]} keypoints (the default is per keypoint "
                             f"of the {skeleton.NUM_KEYPOINTS}-keypoint layout)")
        tolerance_m = KEYPOINT_TOLERANCE_M
    depth = as_float64(depth_map)
    if window > 0:
        size = (1,) * (depth.ndim - 2) + (2 * window + 1,) * 2
        depth = ndimage.minimum_filter(depth, size=size, mode="nearest")
    h, w = depth.shape[-2:]
    with one_torch_thread():
        uv, in_view = camera.project(points)
    pixel = np.rint(to_grid(camera, uv, (h, w))).astype(np.int64)
    flat = np.clip(pixel[..., 1], 0, h - 1) * w + np.clip(pixel[..., 0], 0, w - 1)
    batch = np.broadcast_shapes(depth.shape[:-2], flat.shape[:-1])
    surface = np.take_along_axis(np.broadcast_to(depth.reshape(depth.shape[:-2] + (h * w,)), batch + (h * w,)),
                                 np.broadcast_to(flat, batch + flat.shape[-1:]), axis=-1)
    return in_view, in_view & (np.linalg.norm(points, axis=-1) > surface + tolerance_m)


def stereo_keypoint_visibility(rig: StereoRig, T_world_cams, keypoints_world, vertices, faces, scale: float = 0.5,
                               tolerance_m: float | np.ndarray | None = None, window: int = 0) -> np.ndarray:
    """(..., 2, N) bool visibility in both views of a rig, from body-only depth maps
    rendered at `scale` times the camera resolution.

    T_world_cams: (..., 2, 4, 4) [left, right]; keypoints_world: (..., N, 3); vertices:
    (..., V, 3) the posed body mesh of the same frames; faces: (F, 3).
    """
    T = as_float64(T_world_cams)
    views = []
    for i, camera in enumerate(rig.cameras):
        depth = rasterize_depth(camera, T[..., i, :, :], vertices, faces, scale)
        views.append(keypoint_visibility(camera, T[..., i, :, :], keypoints_world, depth, tolerance_m, window))
    return np.stack(views, axis=-2)
