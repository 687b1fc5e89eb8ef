"""Scaramuzza / OCamCalib fisheye in the JSON layout of UnrealEgo and EgoWholeMocap.

Layout (`fisheye.calibration.json`): `size` [width, height]; `intrinsic` 4x4 whose
[0][2], [1][2] are the image centre (cx, cy) (UnrealEgo files may give `image_center`
instead); `imageCircleRadius`; `polynomialC2W` ("pol"), `polynomialW2C` ("invpol"),
`affine` [c, d, e]; plus `name`, `sensor`, `animated`, `extrinsic`, `radial` and any
other key, which this module keeps verbatim.

Conventions, as in OCamCalib's cam2world/world2cam and the EgoWholeMocap/UnrealEgo
loaders (first image coordinate = u, along the width):
- sensor-plane offsets (x, y) are the pixel offsets (u - cx, v - cy) with the affine
  [[c, d], [e, 1]] removed; rho = |(x, y)|.
- cam2world: the ray through (x, y) is (x, y, pol(rho)) in OCamCalib's frame, whose z
  points backwards (pol(0) = a0 < 0); in our OpenCV camera frame it is (x, y, -pol(rho)).
- world2cam: theta = atan2(z_ocam, |(x, y)|) = atan2(-z, |(x, y)|), from -pi/2 on the
  optical axis, rho = invpol(theta), (u, v) = affine (rho x / r, rho y / r) + (cx, cy).

The file's invpol is only a least-squares fit of the inverse of pol (a few thousandths
of a pixel off). `project` therefore solves pol for rho exactly: a few batched Newton
steps on f(rho) = rho cos(alpha) + pol(rho) sin(alpha) (alpha: the angle to the optical
axis), started from invpol, so that project and unproject are exact inverses over the
whole field of view (invpol must be within 2 px of the exact inverse, which also catches
a W2C pasted from another calibration). `project_w2c` is the plain invpol projection of
the original code.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from body.cameras._array import Array, require_trailing, safe_sqrt, to_torch
from body.cameras._fields import FieldReader, build, read_json
from body.cameras._numeric import newton, polyder, polyval
from body.cameras.base import CameraModel, as_float, check_image_size

# Newton starts from invpol, which must be within _W2C_TOLERANCE_PX of the exact inverse
# (real files: < 0.01 px); from 2 px off, 2 steps already reach float64 precision.
_PROJECT_ITERATIONS = 6
_W2C_TOLERANCE_PX = 2.0
# Beyond this a polynomial z(rho) needs huge alternating coefficients (float32 breaks down).
_FROM_FOV_MAX = math.radians(270)

# Key order of the files; unknown keys follow in their own order.
_LAYOUT_ORDER = ("name", "sensor", "size", "animated", "intrinsic", "imageCircleRadius",
                 "polynomialC2W", "polynomialW2C", "affine", "extrinsic", "radial")
# Keys whose content the dataclass fields own (intrinsic is kept whole, its centre patched).
_OWNED_KEYS = ("model", "size", "imageCircleRadius", "polynomialC2W", "polynomialW2C",
               "affine", "image_center")


@dataclass(frozen=True)
class OCamCamera(CameraModel):
    """OCamCalib model.

    pol_c2w: ascending coefficients a0, a1 (= 0), a2, ... of z_ocam(rho) (pixels).
    pol_w2c: ascending coefficients of rho(theta) (pixels, theta in radians).
    affine: (c, d, e) of the sensor-to-pixel matrix [[c, d], [e, 1]].
    image_circle_radius: rho (pixels) bounding the valid image; fov follows from it.
    extra: the other JSON keys, kept verbatim for a lossless save.
    """

    model: ClassVar[str] = "ocam"
    width: int
    height: int
    cx: float
    cy: float
    pol_c2w: tuple[float, ...]
    pol_w2c: tuple[float, ...]
    image_circle_radius: float
    affine: tuple[float, float, float] = (1.0, 0.0, 0.0)
    extra: dict[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        check_image_size(self.width, self.height, ("size", "size"))
        for name, key in (("cx", "intrinsic"), ("cy", "intrinsic"), ("image_circle_radius", "imageCircleRadius")):
            object.__setattr__(self, name, as_float(getattr(self, name), key))
        for name, key in (("pol_c2w", "polynomialC2W"), ("pol_w2c", "polynomialW2C"), ("affine", "affine")):
            object.__setattr__(self, name, tuple(as_float(c, key) for c in getattr(self, name)))
        object.__setattr__(self, "extra", copy.deepcopy(dict(self.extra)))
        if not self.pol_c2w or not self.pol_c2w[0] < 0:
            raise ValueError("polynomialC2W: a0 must be negative (OCamCalib's z axis points "
                             f"backwards), got {self.pol_c2w[:1]}")
        if not self.pol_w2c:
            raise ValueError("polynomialW2C: expected at least one coefficient")
        if len(self.affine) != 3 or self.affine[0] - self.affine[1] * self.affine[2] == 0:
            raise ValueError(f"affine: expected [c, d, e] with c - d e != 0, got {list(self.affine)}")
        if not self.image_circle_radius > 0:
            raise ValueError(f"imageCircleRadius: must be positive, got {self.image_circle_radius!r}")
        # Exact inversion (and the meaning of fov) need one rho per angle up to the circle
        rho = np.linspace(0.0, self.image_circle_radius, 4097)
        alpha = self._alpha_np(rho)
        if not np.all(np.diff(alpha) > 0):
            raise ValueError("polynomialC2W: the ray angle must increase with rho over [0, imageCircleRadius]")
        # invpol starts project's Newton solve; a poor start would need more iterations
        w2c_error = np.abs(np.polynomial.polynomial.polyval(alpha - math.pi / 2, self.pol_w2c) - rho).max()
        if not w2c_error <= _W2C_TOLERANCE_PX:
            raise ValueError(f"polynomialW2C: does not invert polynomialC2W: off by up to {w2c_error:.3g} px "
                             f"inside the image circle (at most {_W2C_TOLERANCE_PX} px accepted)")

    # --- construction ---------------------------------------------------------------

    @classmethod
    def from_fov(cls, width: int, height: int, fov: float, image_circle_radius: float | None = None,
                 name: str = "rewind") -> OCamCamera:
        """An OCam model of an ideal equidistant lens (angle = rho / f) with the given full
        fov (radians, up to 270 degrees) reached on the image circle (default radius
        min(w, h) / 2, centred in the image).

        pol is a least-squares fit of the equidistant profile (angle error about 1e-6 rad);
        invpol is then fitted to pol as OCamCalib does, raising its degree until it is
        within 1e-4 px, so that files written from it work with the original loaders.
        """
        if not 0 < fov <= _FROM_FOV_MAX:
            raise ValueError(f"fov: expected radians in (0, {_FROM_FOV_MAX:.4f}] (270 degrees), got {fov!r}")
        radius = image_circle_radius if image_circle_radius is not None else min(width, height) / 2
        f = radius / (fov / 2)
        t = np.linspace(0.0, 1.0, 2001)  # rho / radius: keeps the fit well conditioned
        alpha = t * fov / 2
        z = -f * alpha / np.tan(np.where(alpha > 0, alpha, 1.0))  # -rho cot(alpha)
        z[0] = -f
        for degree in range(4, 17):
            powers = [0, *range(2, degree + 1)]  # OCamCalib's pol has no linear term
            coef, *_ = np.linalg.lstsq(t[:, None] ** powers, z, rcond=None)
            pol = [0.0] * (degree + 1)
            for p, c in zip(powers, coef):
                pol[p] = float(c / radius**p)
            fitted = np.arctan2(t * radius, -np.polynomial.polynomial.polyval(t * radius, pol))
            if np.abs(fitted - alpha).max() < 1e-6:
                break
        pol_w2c = _fit_w2c(pol, radius)
        cx, cy = (width - 1) / 2, (height - 1) / 2
        focal = -pol[0]  # paraxial focal length, for consumers of `intrinsic`
        extra = {"name": name, "sensor": [1, 1], "animated": 0,
                 "intrinsic": [[focal, 0, cx, 0], [0, focal, cy, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                 "extrinsic": np.eye(4).tolist(), "radial": 0}
        return cls(width, height, cx, cy, tuple(pol), pol_w2c, radius, extra=extra)

    # --- geometry -------------------------------------------------------------------

    @property
    def fov(self) -> float:
        """Twice the ray angle at rho = image_circle_radius (radians)."""
        return 2.0 * float(self._alpha_np(np.array(self.image_circle_radius)))

    def _alpha_np(self, rho: np.ndarray) -> np.ndarray:
        # angle between the optical axis and the ray through sensor radius rho
        return np.arctan2(rho, -np.polynomial.polynomial.polyval(rho, self.pol_c2w))

    def project_w2c(self, points: Array) -> tuple[Array, Array]:
        """Like `project`, but with the file's fitted invpol only (as OCamCalib's
        world2cam and the EgoWholeMocap code do); for comparison with that code."""
        (p,), restore = to_torch([points])
        require_trailing(p, (3,), "points")
        uv, valid = self._project(p, exact=False)
        return restore(uv), restore(valid)

    def _project(self, points: torch.Tensor, exact: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        x, y, z = points.unbind(-1)
        r = safe_sqrt(x * x + y * y)
        origin = (r == 0) & (z == 0)
        alpha = torch.atan2(r, torch.where(origin, 1.0, z))
        rho = polyval(self.pol_w2c, alpha - math.pi / 2)  # theta = alpha - pi/2
        if exact:
            cos_a, sin_a = torch.cos(alpha), torch.sin(alpha)
            pol, dpol = self.pol_c2w, polyder(self.pol_c2w)
            # (rho, -pol(rho)) parallel to (sin alpha, cos alpha); f' > 0 where the angle grows
            rho = newton(lambda q: (q * cos_a + polyval(pol, q) * sin_a, cos_a + polyval(dpol, q) * sin_a),
                         rho, _PROJECT_ITERATIONS, 0.0, 2.0 * self.image_circle_radius)
        scale = torch.where(r > 0, rho / torch.where(r > 0, r, 1.0), 0.0)
        sx, sy = x * scale, y * scale
        c, d, e = self.affine
        uv = torch.stack([c * sx + d * sy + self.cx, e * sx + sy + self.cy], dim=-1)
        valid = ~origin & (alpha <= self.fov / 2) & self.in_image(uv)
        return uv, valid

    def _unproject(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        du, dv = uv[..., 0] - self.cx, uv[..., 1] - self.cy
        c, d, e = self.affine
        det = c - d * e
        sx, sy = (du - d * dv) / det, (-e * du + c * dv) / det
        rho = safe_sqrt(sx * sx + sy * sy)
        rays = torch.stack([sx, sy, -polyval(self.pol_c2w, rho)], dim=-1)
        rays = rays / torch.linalg.vector_norm(rays, dim=-1, keepdim=True)
        return rays, (rho <= self.image_circle_radius) & self.in_image(uv)

    # --- serialisation --------------------------------------------------------------

    def to_ocam_json(self) -> dict[str, Any]:
        """The calibration-file layout: known keys in the files' order, then the rest."""
        merged = copy.deepcopy(self.extra)
        merged.update({"size": [self.width, self.height], "imageCircleRadius": self.image_circle_radius,
                       "polynomialC2W": list(self.pol_c2w), "polynomialW2C": list(self.pol_w2c),
                       "affine": list(self.affine)})
        if "intrinsic" in merged:
            merged["intrinsic"][0][2], merged["intrinsic"][1][2] = self.cx, self.cy
        else:
            merged["image_center"] = [self.cx, self.cy]
        ordered = {key: merged.pop(key) for key in _LAYOUT_ORDER if key in merged}
        return {**ordered, **merged}

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, **self.to_ocam_json()}

    @classmethod
    def from_dict(cls, data: Any, prefix: str = "") -> OCamCamera:
        """From the calibration-file layout, with or without "model": "ocam".

        The centre comes from `intrinsic` [0][2], [1][2], else `image_center`. The affine
        comes from `affine`, else from keys `c`, `d`, `e` (identity when absent); when both
        are present `affine` wins, as in the EgoWholeMocap loader.
        """
        r = FieldReader(data, prefix)
        width, height = _size(r)
        if "intrinsic" in data:
            intrinsic = r.raw("intrinsic")
            try:
                centre = intrinsic[0][2], intrinsic[1][2]
            except (TypeError, IndexError, KeyError):
                raise r.error("intrinsic", "expected a matrix whose [0][2], [1][2] are the image centre") from None
            cx, cy = (r.as_number("intrinsic", value) for value in centre)
        else:
            cx, cy = r.numbers("image_center", 2)
        if "affine" in data:
            affine = r.numbers("affine", 3)
        else:
            affine = tuple(r.number(key) if key in data else default
                           for key, default in (("c", 1.0), ("d", 0.0), ("e", 0.0)))
        # image_center is ours only when it is where the centre came from
        owned = _OWNED_KEYS if "intrinsic" not in data else tuple(k for k in _OWNED_KEYS if k != "image_center")
        extra = {key: value for key, value in data.items() if key not in owned}
        return build(cls, prefix, width=width, height=height, cx=cx, cy=cy,
                     pol_c2w=r.numbers("polynomialC2W"), pol_w2c=r.numbers("polynomialW2C"),
                     image_circle_radius=r.number("imageCircleRadius"), affine=affine, extra=extra)

    def save(self, path: str | Path) -> None:
        """Write the calibration-file layout (`load_ocam_json` reads it back unchanged)."""
        Path(path).write_text(json.dumps(self.to_ocam_json(), indent=2) + "\n")


def load_ocam_json(path: str | Path) -> OCamCamera:
    """Read an UnrealEgo / EgoWholeMocap `fisheye.calibration.json`."""
    path = Path(path)
    data = read_json(path)
    return OCamCamera.from_dict(data, prefix=f"{path.name}: ")


def _size(r: FieldReader) -> tuple[int, int]:
    size = r.raw("size")
    if (not isinstance(size, list) or len(size) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) for v in size)):
        raise r.error("size", f"expected [width, height] integers, got {size!r}")
    return size[0], size[1]


def _fit_w2c(pol: list[float], radius: float, tolerance_px: float = 1e-4) -> tuple[float, ...]:
    """Fit invpol: rho(theta) over the valid field of view, lowest degree within tolerance."""
    rho = np.linspace(0.0, radius, 4001)
    theta = np.arctan2(np.polynomial.polynomial.polyval(rho, pol), rho)
    best = None
    for degree in range(4, 25):
        coef = np.polynomial.polynomial.polyfit(theta, rho, degree)
        error = np.abs(np.polynomial.polynomial.polyval(theta, coef) - rho).max()
        if best is None or error < best[0]:
            best = (error, coef)
        if error < tolerance_px:
            break
    return tuple(float(c) for c in best[1])
