"""The camera-model interface that every lens model implements.

Conventions (DESIGN.md): metres; the camera frame is OpenCV's (x right, y down,
z forward); pixels (u, v) have u along the width and v along the height, with the origin
at the centre of the top-left pixel, so the image covers u in [-0.5, width - 0.5] and
v in [-0.5, height - 0.5].

All methods take torch tensors (any batch shape, float32/float64, differentiable) or
numpy arrays, and return the type they were given.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import torch

from body.cameras._array import Array, require_trailing, to_torch
from body.geometry import apply_transform as _transform_points, invert_transform as _invert


class CameraModel(ABC):
    """A lens model: `project` camera-frame points to pixels, `unproject` pixels to rays.

    Attributes every model has:
        width, height: image size in pixels.
        fov: full field of view in radians: twice the largest angle between the
            optical axis and a ray the model accepts as valid (may exceed pi).
    """

    #: name written as "model" in the camera's dict form
    model: ClassVar[str]
    width: int
    height: int
    fov: float

    def project(self, points: Array) -> tuple[Array, Array]:
        """Camera-frame points (..., 3) -> pixels uv (..., 2) and valid (...,) bool.

        Invalid: at the camera centre, behind the camera or beyond the model's maximum
        angle, outside the image circle or outside the image. uv stays finite there.
        """
        (p,), restore = to_torch([points])
        require_trailing(p, (3,), "points")
        uv, valid = self._project(p)
        return restore(uv), restore(valid)

    def unproject(self, uv: Array) -> tuple[Array, Array]:
        """Pixels (..., 2) -> unit rays (..., 3) in the camera frame and valid (...,) bool.

        Invalid: outside the image, or outside the model's valid image region (image
        circle, maximum angle); the ray stays finite there.
        """
        (q,), restore = to_torch([uv])
        require_trailing(q, (2,), "uv")
        rays, valid = self._unproject(q)
        return restore(rays), restore(valid)

    def project_world(self, points_world: Array, T_world_cam: Array) -> tuple[Array, Array]:
        """World points (..., N, 3) seen from camera poses T_world_cam (..., 4, 4)
        (camera-to-world) -> uv (..., N, 2), valid (..., N); leading axes broadcast."""
        (p, T), restore = to_torch([points_world, T_world_cam])
        require_trailing(p, (3,), "points_world")
        require_trailing(T, (4, 4), "T_world_cam")
        uv, valid = self._project(_transform_points(_invert(T), p))
        return restore(uv), restore(valid)

    def in_image(self, uv: torch.Tensor) -> torch.Tensor:
        """(..., 2) -> (...,) bool: the pixel lies on the image."""
        u, v = uv[..., 0], uv[..., 1]
        return (u >= -0.5) & (u <= self.width - 0.5) & (v >= -0.5) & (v <= self.height - 0.5)

    @abstractmethod
    def _project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`project` on a floating tensor of shape (..., 3)."""

    @abstractmethod
    def _unproject(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`unproject` on a floating tensor of shape (..., 2)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters, including "model"."""

    @classmethod
    @abstractmethod
    def from_dict(cls, data: Any, prefix: str = "") -> CameraModel:
        """Inverse of `to_dict`; raises ValueError("{prefix}{key}: ...") naming a bad key."""


def as_float(value: Any, key: str) -> float:
    """A finite Python float (so dict forms serialise), or ValueError naming `key`."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, (bool, str, bytes)) or not math.isfinite(number):
        raise ValueError(f"{key}: expected a finite number, got {value!r}")
    return number


def check_image_size(width: Any, height: Any, keys: tuple[str, str] = ("width", "height")) -> None:
    """Raise ValueError naming the key unless width and height are positive integers."""
    for key, value in zip(keys, (width, height)):
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise ValueError(f"{key}: expected a positive integer, got {value!r}")
