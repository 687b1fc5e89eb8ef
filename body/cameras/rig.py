"""A head-mounted stereo pair: two camera models and their placement on the device.

The device frame is the midpoint of the two cameras, with camera axes (DESIGN.md);
`T_device_left` / `T_device_right` are camera-to-device transforms, so their
translations are opposite. Per-frame poses are camera-to-world (`T_world_cam`).

`rig.json`:
    {"format": "rewind.rig/1",
     "left": {"model": "ocam" | "equidistant" | "pinhole", ...parameters},
     "right": {...}, "T_device_left": 4x4, "T_device_right": 4x4}
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from body.cameras._array import Array, require_trailing, to_torch
from body.cameras._fields import FieldReader, read_json
from body.cameras.base import CameraModel
from body.cameras.registry import camera_from_dict
from body.geometry import apply_transform as _transform_points, invert_transform as _invert

RIG_FORMAT = "rewind.rig/1"
# JSON keeps floats exactly, so these only absorb the rounding of the user's own numbers.
_ROTATION_TOLERANCE = 1e-6
_MIDPOINT_TOLERANCE_M = 1e-6

Matrix4 = tuple[tuple[float, float, float, float], ...]


@dataclass(frozen=True)
class StereoRig:
    """left, right: the two lenses; T_device_left, T_device_right: (4, 4) camera-to-device."""

    left: CameraModel
    right: CameraModel
    T_device_left: Matrix4
    T_device_right: Matrix4

    def __post_init__(self) -> None:
        for key in ("left", "right"):
            if not isinstance(getattr(self, key), CameraModel):
                raise TypeError(f"{key}: expected a CameraModel, got {type(getattr(self, key)).__name__}")
        for key in ("T_device_left", "T_device_right"):
            object.__setattr__(self, key, _rigid(getattr(self, key), key))
        midpoint = (np.array(self.T_device_left)[:3, 3] + np.array(self.T_device_right)[:3, 3]) / 2
        if np.abs(midpoint).max() > _MIDPOINT_TOLERANCE_M:
            raise ValueError("T_device_left: the device origin must be the midpoint of the cameras; "
                             f"T_device_left and T_device_right translations average to {midpoint.tolist()}")

    @classmethod
    def symmetric(cls, left: CameraModel, right: CameraModel, baseline: float) -> StereoRig:
        """Parallel cameras on the device x axis, left at -baseline / 2, right at +baseline / 2."""
        T_left, T_right = np.eye(4), np.eye(4)
        T_left[0, 3], T_right[0, 3] = -baseline / 2, baseline / 2
        return cls(left, right, T_left, T_right)

    @property
    def cameras(self) -> tuple[CameraModel, CameraModel]:
        return self.left, self.right

    @property
    def baseline(self) -> float:
        """Distance between the two camera centres (m)."""
        return float(np.linalg.norm(np.array(self.T_device_left)[:3, 3] - np.array(self.T_device_right)[:3, 3]))

    def camera_poses(self, T_world_device: Array) -> Array:
        """Device poses (..., 4, 4) -> camera-to-world poses (..., 2, 4, 4), [left, right]."""
        (T,), restore = to_torch([T_world_device])
        require_trailing(T, (4, 4), "T_world_device")
        return restore(self._camera_poses(T))

    def project_world(self, points_world: Array, T_world_cams: Array) -> tuple[Array, Array]:
        """World points (..., N, 3) into both views.

        T_world_cams: (..., 2, 4, 4) camera-to-world poses, [left, right] (see
        `camera_poses`). Returns uv (..., 2, N, 2) and valid (..., 2, N).
        """
        (p, T), restore = to_torch([points_world, T_world_cams])
        require_trailing(p, (3,), "points_world")
        require_trailing(T, (2, 4, 4), "T_world_cams")
        points_cam = _transform_points(_invert(T), p[..., None, :, :])  # (..., 2, N, 3)
        views = [cam._project(points_cam[..., i, :, :]) for i, cam in enumerate(self.cameras)]
        uv = torch.stack([view[0] for view in views], dim=-3)
        valid = torch.stack([view[1] for view in views], dim=-2)
        return restore(uv), restore(valid)

    def _camera_poses(self, T_world_device: torch.Tensor) -> torch.Tensor:
        T_device_cams = torch.tensor([self.T_device_left, self.T_device_right],
                                     dtype=T_world_device.dtype, device=T_world_device.device)
        return T_world_device[..., None, :, :] @ T_device_cams

    def to_dict(self) -> dict[str, Any]:
        return {"format": RIG_FORMAT, "left": self.left.to_dict(), "right": self.right.to_dict(),
                "T_device_left": [list(row) for row in self.T_device_left],
                "T_device_right": [list(row) for row in self.T_device_right]}

    @classmethod
    def from_dict(cls, data: Any, prefix: str = "rig.json: ") -> StereoRig:
        """Validate and build; ValueError messages name the bad field, e.g.
        "rig.json: left.model: unknown camera model 'foo' (expected one of ...)"."""
        r = FieldReader(data, prefix)
        if r.raw("format") != RIG_FORMAT:
            raise r.error("format", f"expected {RIG_FORMAT!r}, got {r.raw('format')!r}")
        left = camera_from_dict(r.raw("left"), f"{prefix}left.")
        right = camera_from_dict(r.raw("right"), f"{prefix}right.")
        transforms = {key: r.matrix(key, 4, 4) for key in ("T_device_left", "T_device_right")}
        try:
            return cls(left, right, **transforms)
        except ValueError as exc:
            raise ValueError(f"{prefix}{exc}") from None


def load_rig(path: str | Path) -> StereoRig:
    """Read a rig.json; errors are prefixed with the file name."""
    path = Path(path)
    data = read_json(path)
    return StereoRig.from_dict(data, prefix=f"{path.name}: ")


def save_rig(rig: StereoRig, path: str | Path) -> None:
    Path(path).write_text(json.dumps(rig.to_dict(), indent=2) + "\n")


def _rigid(T: Any, key: str) -> Matrix4:
    """A 4x4 rigid transform as nested tuples, or ValueError naming `key`."""
    M = np.asarray(T, dtype=float)
    if M.shape != (4, 4) or not np.isfinite(M).all():
        raise ValueError(f"{key}: expected a finite 4x4 matrix, got shape {M.shape}")
    R = M[:3, :3]
    if (not np.allclose(R.T @ R, np.eye(3), atol=_ROTATION_TOLERANCE) or np.linalg.det(R) <= 0
            or not np.array_equal(M[3], [0.0, 0.0, 0.0, 1.0])):
        raise ValueError(f"{key}: not a rigid transform (rotation must be orthonormal with "
                         "determinant +1, last row [0, 0, 0, 1])")
    return tuple(tuple(float(v) for v in row) for row in M)
