"""A CPU z-buffer triangle rasterizer for any camera model, fisheye included.

How it works, and what it approximates:
- Vertices are projected one by one with the camera model (`CameraModel.project`), then
  each triangle is filled as the straight-edged triangle between its three projected
  vertices. Under a fisheye lens the true image of a triangle has curved edges; for
  triangles a few pixels across (the Anny mesh, a finely tessellated room) the
  difference is well under a pixel. Large triangles must be subdivided by the caller.
- Depth is NOT interpolated in the image: each covered pixel intersects its own ray
  (from `CameraModel.unproject`) with the triangle's plane, so depth (the distance from
  the camera centre along the ray, metres) and barycentric coordinates are exact on the
  plane, for every lens model. Where the straight-edge approximation lets a ray miss
  its triangle, the depth is clamped to the triangle's depth range.
- A vertex is usable when its projection is meaningful: `project` calls it valid, or
  it lies off the image but `unproject` maps its pixel back onto its ray (so triangles
  that straddle the image border or the fisheye image circle are still drawn, then
  clipped per pixel). A triangle is dropped when a vertex is unusable (behind a pinhole,
  beyond the lens' range), when it faces away (`cull_backfaces`), or when its image
  winding contradicts its 3D facing (a triangle folded through the lens' singularity).
- Pixels the camera calls invalid (outside the fisheye image circle) stay background.

Pixel (u, v) = (column, row) with the origin at the centre of the top-left pixel, as in
`body.cameras`. Everything runs in numpy and numba (`cache=True`: compiled once into
`__pycache__`); inputs may be numpy arrays or torch tensors.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch
from numba import njit

from body.cameras import CameraModel

# A vertex off the image is usable when unproject(project(p)) is within this of p's
# direction (1 - cos: 1e-6 is 1.4 mrad, a tenth of a pixel for a 256 px fisheye).
_ROUND_TRIP_TOLERANCE = 1e-6
# Side of the test triangle (metres at 1 m) that measures the lens' image orientation.
_ORIENTATION_PROBE = 1e-3


@dataclass(frozen=True)
class Raster:
    """Per-pixel result of `rasterize`, with the batch axes of the call in front.

    depth: (..., H, W) float32 distance from the camera centre along the pixel's ray (m),
        inf on background.
    face: (..., H, W) int32 index of the visible triangle, -1 on background.
    bary: (..., H, W, 3) float32 barycentric coordinates of the visible point with
        respect to the triangle's three vertices (sum 1; zeros on background).
    """

    depth: np.ndarray
    face: np.ndarray
    bary: np.ndarray


@dataclass(frozen=True, eq=False)
class _PixelGrid:
    """One camera's raster: unit rays (h, w, 3) float64, valid (h, w) bool, and the sign
    of the image-space area of a triangle that faces the camera (+1 or -1)."""

    rays: np.ndarray
    valid: np.ndarray
    orientation: int


def rasterize(camera: CameraModel, T_world_cam, vertices, faces, cull_backfaces: bool = True) -> Raster:
    """Rasterize a mesh at the camera's full resolution.

    T_world_cam: (..., 4, 4) camera-to-world poses; vertices: (..., V, 3) world points
    (batch axes broadcast, e.g. several frames or views of one lens); faces: (F, 3)
    vertex indices, counter-clockwise seen from the front (outward normals).
    """
    grid = _pixel_grid(camera, camera.height, camera.width)
    depth, face, points, batch = _rasterize_batch(camera, grid, T_world_cam, vertices, faces, cull_backfaces)
    bary = np.zeros(face.shape + (3,), dtype=np.float32)
    faces32 = _faces32(faces)
    for b in range(len(points)):
        _barycentric_kernel(points[b], faces32, grid.rays, depth[b], face[b], bary[b])
    shape = batch + face.shape[1:]
    return Raster(depth.reshape(shape), face.reshape(shape), bary.reshape(shape + (3,)))


def rasterize_depth(camera: CameraModel, T_world_cam, vertices, faces, scale: float = 0.5,
                    cull_backfaces: bool = True) -> np.ndarray:
    """The cheap path for visibility tests: depth only, on a grid `scale` times the
    camera's resolution. Returns (..., round(H scale), round(W scale)) float32; its pixel
    (i, j) covers the camera's pixels around ((j + 0.5) / sx - 0.5, (i + 0.5) / sy - 0.5)."""
    if not 0 < scale <= 1:
        raise ValueError(f"scale: expected a value in (0, 1], got {scale!r}")
    h, w = max(1, round(camera.height * scale)), max(1, round(camera.width * scale))
    grid = _pixel_grid(camera, h, w)
    depth, _, _, batch = _rasterize_batch(camera, grid, T_world_cam, vertices, faces, cull_backfaces)
    return depth.reshape(batch + depth.shape[1:])


def camera_points(T_world_cam, points_world) -> np.ndarray:
    """World points (..., N, 3) -> camera frame (..., N, 3) float64, for camera-to-world
    poses (..., 4, 4) (batch axes broadcast)."""
    T, p = as_float64(T_world_cam), as_float64(points_world)
    # p_cam = R^T (p - t)
    return np.einsum("...ji,...nj->...ni", T[..., :3, :3], p - T[..., None, :3, 3])


def to_grid(camera: CameraModel, uv: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Camera pixels (..., 2) -> coordinates on a (h, w) grid covering the same image."""
    sx, sy = shape[1] / camera.width, shape[0] / camera.height
    return (uv + 0.5) * np.array([sx, sy]) - 0.5


def _rasterize_batch(camera, grid, T_world_cam, vertices, faces, cull_backfaces):
    """Project and rasterize every view of the batch: depth (B, h, w), face (B, h, w),
    camera-frame points (B, V, 3) and the batch shape."""
    T, v = as_float64(T_world_cam), as_float64(vertices)
    batch = np.broadcast_shapes(T.shape[:-2], v.shape[:-2])
    T = np.broadcast_to(T, batch + (4, 4)).reshape(-1, 4, 4)
    v = np.broadcast_to(v, batch + v.shape[-2:]).reshape(-1, v.shape[-2], 3)
    points = camera_points(T, v)
    uv, usable = _project(camera, points)
    uv = to_grid(camera, uv, grid.valid.shape)
    faces32 = _faces32(faces)
    h, w = grid.valid.shape
    depth = np.full((len(points), h, w), np.inf, dtype=np.float32)
    face = np.full((len(points), h, w), -1, dtype=np.int32)
    for b in range(len(points)):
        _raster_kernel(uv[b], points[b], usable[b], faces32, grid.rays, grid.valid, grid.orientation,
                       cull_backfaces, depth[b], face[b])
    return depth, face, points, batch


def _project(camera: CameraModel, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (..., 3) float64 -> pixels (..., 2) float64 and usable (...,) bool.

    The lens model runs in float32 (1.7x faster; 1e-5 px is plenty for coverage: depth
    and barycentrics come from the float64 points and rays)."""
    with one_torch_thread():
        uv, valid = camera.project(points.astype(np.float32))
        uv = uv.astype(np.float64)
        distance = np.linalg.norm(points, axis=-1)
        off = ~valid & (distance > 0) & np.isfinite(uv).all(-1)  # only these need the round trip
        rays, _ = camera.unproject(uv[off].astype(np.float32))
    usable = valid.copy()
    usable[off] = np.einsum("ni,ni->n", rays, points[off]) >= (1.0 - _ROUND_TRIP_TOLERANCE) * distance[off]
    return uv, usable


_torch_threads_lock = threading.Lock()
_torch_threads_users = 0
_torch_threads_saved = 1


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Run camera-model (torch) code on one intra-op thread: on up to ~10^4 points its
    ~100 elementwise ops are overhead-bound, and torch's thread pool makes them about
    5x slower on an idle 2-core CPU and up to 100x slower on a busy one. Nested and
    concurrent users share one switch; the previous setting comes back after the last."""
    global _torch_threads_users, _torch_threads_saved
    with _torch_threads_lock:
        if _torch_threads_users == 0:
            _torch_threads_saved = torch.get_num_threads()
            torch.set_num_threads(1)
        _torch_threads_users += 1
    try:
        yield
    finally:
        with _torch_threads_lock:
            _torch_threads_users -= 1
            if _torch_threads_users == 0:
                torch.set_num_threads(_torch_threads_saved)


@functools.lru_cache(maxsize=16)
def _pixel_grid(camera: CameraModel, h: int, w: int) -> _PixelGrid:
    sx, sy = camera.width / w, camera.height / h
    u, v = np.meshgrid((np.arange(w) + 0.5) * sx - 0.5, (np.arange(h) + 0.5) * sy - 0.5)
    # A small triangle on the optical axis that faces the camera (normal towards it).
    e = _ORIENTATION_PROBE
    with one_torch_thread():
        rays, valid = camera.unproject(np.stack([u, v], axis=-1))
        probe, _ = camera.project(np.array([[0.0, 0.0, 1.0], [0.0, e, 1.0], [e, 0.0, 1.0]]))
    (u0, v0), (u1, v1), (u2, v2) = probe
    area = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
    rays, valid = np.ascontiguousarray(rays), np.ascontiguousarray(valid)
    rays.flags.writeable = False
    valid.flags.writeable = False
    return _PixelGrid(rays, valid, int(math.copysign(1.0, area)))


def as_float64(x) -> np.ndarray:
    """A numpy array, a torch tensor (any device, with or without grad) or nested lists
    -> a float64 numpy array."""
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def _faces32(faces) -> np.ndarray:
    if isinstance(faces, torch.Tensor):
        faces = faces.detach().cpu().numpy()
    return np.ascontiguousarray(faces, dtype=np.int32)


@njit(cache=True, nogil=True)
def _raster_kernel(uv, points, usable, faces, rays, pixel_valid, orientation, cull_backfaces, depth, face_id):
    """Fill `depth` / `face_id` (h, w) in place with the nearest triangle per pixel."""
    h, w = pixel_valid.shape
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        if not (usable[i0] and usable[i1] and usable[i2]):
            continue
        p0x, p0y, p0z = points[i0, 0], points[i0, 1], points[i0, 2]
        e1x, e1y, e1z = points[i1, 0] - p0x, points[i1, 1] - p0y, points[i1, 2] - p0z
        e2x, e2y, e2z = points[i2, 0] - p0x, points[i2, 1] - p0y, points[i2, 2] - p0z
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        # n . p0 < 0: the camera centre is on the front side
        nd = nx * p0x + ny * p0y + nz * p0z
        if cull_backfaces and nd >= 0.0:
            continue
        u0, v0, u1, v1, u2, v2 = uv[i0, 0], uv[i0, 1], uv[i1, 0], uv[i1, 1], uv[i2, 0], uv[i2, 1]
        area = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
        if area * orientation * nd >= 0.0:  # degenerate, or winding contradicts facing
            continue
        lo_u, hi_u = min(u0, u1, u2), max(u0, u1, u2)
        lo_v, hi_v = min(v0, v1, v2), max(v0, v1, v2)
        if hi_u < 0.0 or hi_v < 0.0 or lo_u > w - 1.0 or lo_v > h - 1.0:
            continue
        x0, x1 = int(math.ceil(max(lo_u, 0.0))), int(math.floor(min(hi_u, w - 1.0)))
        y0, y1 = int(math.ceil(max(lo_v, 0.0))), int(math.floor(min(hi_v, h - 1.0)))
        sign = 1.0 if area > 0.0 else -1.0
        d_max = max(math.sqrt(p0x * p0x + p0y * p0y + p0z * p0z),
                    math.sqrt(points[i1, 0] ** 2 + points[i1, 1] ** 2 + points[i1, 2] ** 2),
                    math.sqrt(points[i2, 0] ** 2 + points[i2, 1] ** 2 + points[i2, 2] ** 2))
        d_plane = abs(nd) / math.sqrt(nx * nx + ny * ny + nz * nz)  # nearest point of the plane
        for y in range(y0, y1 + 1):
            for x in range(x0, x1 + 1):
                # inclusive edges, evaluated identically by the two triangles sharing an
                # edge: pixels on it are drawn by both, so a closed mesh has no cracks
                if (sign * _edge(uv, i1, i2, x, y) < 0.0 or sign * _edge(uv, i2, i0, x, y) < 0.0
                        or sign * _edge(uv, i0, i1, x, y) < 0.0 or not pixel_valid[y, x]):
                    continue
                den = nx * rays[y, x, 0] + ny * rays[y, x, 1] + nz * rays[y, x, 2]
                t = nd / den if den * nd > 0.0 else d_max
                t = min(max(t, d_plane), d_max)
                if t < depth[y, x]:
                    depth[y, x] = t
                    face_id[y, x] = f


@njit(cache=True, nogil=True, inline="always")
def _edge(uv, a, b, x, y):
    """Signed area of (uv[a], uv[b], pixel), > 0 on the left of a -> b; evaluated from the
    lexicographically smaller end, so that (a, b) and (b, a) (or duplicated vertices at
    the same place) give exactly opposite values."""
    ua, va, ub, vb = uv[a, 0], uv[a, 1], uv[b, 0], uv[b, 1]
    if ua > ub or (ua == ub and va > vb):
        return -((ua - ub) * (y - vb) - (va - vb) * (x - ub))
    return (ub - ua) * (y - va) - (vb - va) * (x - ua)


@njit(cache=True, nogil=True)
def _barycentric_kernel(points, faces, rays, depth, face_id, bary):
    """Barycentric coordinates of each pixel's surface point (depth x ray) in its face."""
    h, w = face_id.shape
    for y in range(h):
        for x in range(w):
            f = face_id[y, x]
            if f < 0:
                continue
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            ax, ay, az = points[i1, 0] - points[i0, 0], points[i1, 1] - points[i0, 1], points[i1, 2] - points[i0, 2]
            bx, by, bz = points[i2, 0] - points[i0, 0], points[i2, 1] - points[i0, 1], points[i2, 2] - points[i0, 2]
            t = depth[y, x]
            cx = t * rays[y, x, 0] - points[i0, 0]
            cy = t * rays[y, x, 1] - points[i0, 1]
            cz = t * rays[y, x, 2] - points[i0, 2]
            aa, ab, bb = ax * ax + ay * ay + az * az, ax * bx + ay * by + az * bz, bx * bx + by * by + bz * bz
            ca, cb = cx * ax + cy * ay + cz * az, cx * bx + cy * by + cz * bz
            det = aa * bb - ab * ab
            b1 = max((bb * ca - ab * cb) / det, 0.0)
            b2 = max((aa * cb - ab * ca) / det, 0.0)
            b0 = max(1.0 - b1 - b2, 0.0)
            s = b0 + b1 + b2  # never 0: b0 >= 1 when both others were clipped
            bary[y, x, 0] = b0 / s
            bary[y, x, 1] = b1 / s
            bary[y, x, 2] = b2 / s
