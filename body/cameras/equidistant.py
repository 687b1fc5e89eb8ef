"""Equidistant / Kannala-Brandt fisheye, compatible with `cv2.fisheye`.

A ray at angle theta from the optical axis lands at distorted radius
theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8) in normalised
coordinates: u = fx theta_d cos(phi) + cx, v = fy theta_d sin(phi) + cy (skew 0). For
z > 0 this is exactly `cv2.fisheye.projectPoints` with K = [[fx, 0, cx], [0, fy, cy],
[0, 0, 1]] and D = (k1, k2, k3, k4). Unlike OpenCV, theta is the angle of the 3D ray
itself, so fields of view beyond 180 degrees work: a point slightly behind the image
plane is valid while theta <= fov / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch

from body.cameras._array import safe_sqrt
from body.cameras._fields import FieldReader, build
from body.cameras._numeric import newton, polyder, polyval
from body.cameras.base import CameraModel, as_float, check_image_size

# Newton from theta = theta_d: converges to float64 precision in < 6 steps for any
# monotone profile we accept; the margin covers strong distortion near fov / 2.
_UNPROJECT_ITERATIONS = 12


@dataclass(frozen=True)
class EquidistantCamera(CameraModel):
    """Kannala-Brandt fisheye.

    fov: full field of view (radians), the maximum angle of a valid ray being fov / 2.
    image_circle_radius: pixels from (cx, cy) beyond which pixels are invalid; None
        for no limit other than fov and the image bounds.
    """

    model: ClassVar[str] = "equidistant"
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fov: float = math.pi
    image_circle_radius: float | None = None

    def __post_init__(self) -> None:
        check_image_size(self.width, self.height)
        for key in ("fx", "fy", "cx", "cy", "fov"):
            object.__setattr__(self, key, as_float(getattr(self, key), key))
        if self.image_circle_radius is not None:
            object.__setattr__(self, "image_circle_radius", as_float(self.image_circle_radius, "image_circle_radius"))
        object.__setattr__(self, "k", tuple(as_float(c, "k") for c in self.k))
        if len(self.k) != 4:
            raise ValueError(f"k: expected 4 coefficients k1..k4, got {len(self.k)}")
        for key in ("fx", "fy"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: focal length must be positive, got {getattr(self, key)!r}")
        if not 0 < self.fov < 2 * math.pi:
            raise ValueError(f"fov: expected radians in (0, 2 pi), got {self.fov!r}")
        if self.image_circle_radius is not None and not self.image_circle_radius > 0:
            raise ValueError(f"image_circle_radius: must be positive or null, got {self.image_circle_radius!r}")
        # Newton in unproject and the validity test need theta_d increasing up to fov / 2
        theta = np.linspace(0.0, self.fov / 2, 4097)
        if not np.all(np.diff(self._theta_d_np(theta)) > 0):
            raise ValueError("k: theta_d(theta) must increase over [0, fov / 2]")

    @classmethod
    def from_fov(cls, width: int, height: int, fov: float,
                 image_circle_radius: float | None = None) -> EquidistantCamera:
        """Ideal equidistant lens (k = 0) whose fov / 2 lands on the image circle.

        The circle defaults to the largest one centred in the image, radius min(w, h) / 2.
        """
        radius = image_circle_radius if image_circle_radius is not None else min(width, height) / 2
        f = radius / (fov / 2)
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2, fov=fov,
                   image_circle_radius=radius)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix for cv2.fisheye."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def D(self) -> np.ndarray:
        """(4,) distortion (k1, k2, k3, k4) for cv2.fisheye."""
        return np.array(self.k)

    @property
    def _coeffs(self) -> tuple[float, ...]:
        # theta_d as an ascending polynomial in theta
        k1, k2, k3, k4 = self.k
        return (0.0, 1.0, 0.0, k1, 0.0, k2, 0.0, k3, 0.0, k4)

    def _theta_d_np(self, theta: np.ndarray) -> np.ndarray:
        return np.polynomial.polynomial.polyval(theta, self._coeffs)

    def _project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x, y, z = points.unbind(-1)
        r = safe_sqrt(x * x + y * y)
        origin = (r == 0) & (z == 0)
        theta = torch.atan2(r, torch.where(origin, 1.0, z))
        # theta_d / r: the radial scale; theta / r -> 1 / z on the axis
        r_safe = torch.where(r > 0, r, 1.0)
        scale = torch.where(r > 0, polyval(self._coeffs, theta) / r_safe, 1.0 / torch.where(origin, 1.0, z))
        uv = torch.stack([self.fx * x * scale + self.cx, self.fy * y * scale + self.cy], dim=-1)
        valid = ~origin & (theta <= self.fov / 2) & self._in_circle(uv) & self.in_image(uv)
        return uv, valid

    def _unproject(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        xd = (uv[..., 0] - self.cx) / self.fx
        yd = (uv[..., 1] - self.cy) / self.fy
        theta_d = safe_sqrt(xd * xd + yd * yd)
        coeffs, dcoeffs = self._coeffs, polyder(self._coeffs)
        theta = newton(lambda t: (polyval(coeffs, t) - theta_d, polyval(dcoeffs, t)),
                       theta_d, _UNPROJECT_ITERATIONS, 0.0, math.pi)
        # sin(theta) / theta_d scales the distorted offset to the ray's lateral part
        lateral = torch.where(theta_d > 0, torch.sin(theta) / torch.where(theta_d > 0, theta_d, 1.0), 0.0)
        rays = torch.stack([xd * lateral, yd * lateral, torch.cos(theta)], dim=-1)
        theta_d_max = float(self._theta_d_np(np.array(self.fov / 2)))
        valid = (theta_d <= theta_d_max) & self._in_circle(uv) & self.in_image(uv)
        return rays, valid

    def _in_circle(self, uv: torch.Tensor) -> torch.Tensor:
        if self.image_circle_radius is None:
            return torch.ones_like(uv[..., 0], dtype=torch.bool)
        du, dv = uv[..., 0] - self.cx, uv[..., 1] - self.cy
        return du * du + dv * dv <= self.image_circle_radius**2

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "width": self.width, "height": self.height,
                "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "k": list(self.k), "fov": self.fov, "image_circle_radius": self.image_circle_radius}

    @classmethod
    def from_dict(cls, data: Any, prefix: str = "") -> EquidistantCamera:
        r = FieldReader(data, prefix)
        return build(cls, prefix, width=r.integer("width"), height=r.integer("height"),
                     **{key: r.number(key) for key in ("fx", "fy", "cx", "cy", "fov")},
                     k=r.numbers("k", 4), image_circle_radius=r.optional_number("image_circle_radius"))
