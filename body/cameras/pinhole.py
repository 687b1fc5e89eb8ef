"""Pinhole camera (no distortion), for ordinary photos."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch

from body.cameras._fields import FieldReader, build
from body.cameras.base import CameraModel, as_float, check_image_size

# the diagonal of a 36 x 24 mm frame, to which "35 mm equivalent" focal lengths refer
FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)


@dataclass(frozen=True)
class PinholeCamera(CameraModel):
    """u = fx x / z + cx, v = fy y / z + cy. Valid: z > 0 and on the image."""

    model: ClassVar[str] = "pinhole"
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        check_image_size(self.width, self.height)
        for key in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, key, as_float(getattr(self, key), key))
        for key in ("fx", "fy"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: focal length must be positive, got {getattr(self, key)!r}")

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov(self) -> float:
        """Twice the angle between the optical axis and the farthest image corner."""
        corners_u = np.array([-0.5, self.width - 0.5]) - self.cx
        corners_v = np.array([-0.5, self.height - 0.5]) - self.cy
        tan_max = np.hypot(np.abs(corners_u).max() / self.fx, np.abs(corners_v).max() / self.fy)
        return 2.0 * math.atan(tan_max)

    def _project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x, y, z = points.unbind(-1)
        in_front = z > 0
        z_safe = torch.where(in_front, z, 1.0)  # behind: finite (meaningless) uv, flagged invalid
        uv = torch.stack([self.fx * x / z_safe + self.cx, self.fy * y / z_safe + self.cy], dim=-1)
        return uv, in_front & self.in_image(uv)

    def _unproject(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = (uv[..., 0] - self.cx) / self.fx
        y = (uv[..., 1] - self.cy) / self.fy
        rays = torch.stack([x, y, torch.ones_like(x)], dim=-1)
        return rays / torch.linalg.vector_norm(rays, dim=-1, keepdim=True), self.in_image(uv)

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "width": self.width, "height": self.height,
                "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}

    @classmethod
    def from_dict(cls, data: Any, prefix: str = "") -> PinholeCamera:
        r = FieldReader(data, prefix)
        return build(cls, prefix, width=r.integer("width"), height=r.integer("height"),
                     **{key: r.number(key) for key in ("fx", "fy", "cx", "cy")})
