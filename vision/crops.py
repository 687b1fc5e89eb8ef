"""Person crops: boxes around keypoints and the affine maps from an image into a
network's input. A map A (2, 3) takes image pixels to input pixels, x' = A [x, y, 1]."""

from __future__ import annotations

import math

import cv2
import numpy as np

_ALIAS_FREE = 0.75  # crops that shrink the image more are area-averaged first


def person_box(xy: np.ndarray, valid: np.ndarray, aspect: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre (2,), size (2,) [w, h]) of the box around the valid keypoints (K, 2),
    grown by `margin` and widened or heightened to `aspect` = h / w."""
    points = xy[valid]
    low, high = points.min(axis=0), points.max(axis=0)
    centre, size = (low + high) / 2, (high - low) * margin
    h = max(size[1], size[0] * aspect, 1.0)
    return centre, np.array([h / aspect, h])


def crop_transform(centre, size, out_size: tuple[int, int], rotation_deg: float = 0.0) -> np.ndarray:
    """A (2, 3) that maps the box (centre, size [w, h], turned by `rotation_deg`) onto
    an (H, W) = `out_size` input."""
    h, w = out_size
    scale = w / size[0]
    a = math.radians(rotation_deg)
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]) * scale
    out_centre = np.array([(w - 1) / 2, (h - 1) / 2])
    return np.concatenate([rot, (out_centre - rot @ np.asarray(centre, dtype=np.float64))[:, None]], axis=1)


def whole_image(width: int, height: int, out_size: tuple[int, int]) -> np.ndarray:
    """A (2, 3) that fits the whole image into the input, centred (letterboxed)."""
    h, w = out_size
    side = max(width / w, height / h)
    return crop_transform(((width - 1) / 2, (height - 1) / 2), (side * w, side * h), out_size)


def warp(image: np.ndarray, A: np.ndarray, out_size: tuple[int, int], nearest: bool = False) -> np.ndarray:
    """Resample `image` through A into (H, W) = `out_size`; outside the image is 0.
    A crop that shrinks the image is area-averaged first, so that it does not alias:
    a photo looks the same to the network whatever its resolution."""
    scale = math.sqrt(abs(np.linalg.det(A[:, :2])))
    if not nearest and scale < _ALIAS_FREE:
        h, w = image.shape[:2]
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        fx, fy = size[0] / w, size[1] / h
        # pixels of the smaller image -> of the original, then through A
        S = np.array([[1 / fx, 0.0, 0.5 / fx - 0.5], [0.0, 1 / fy, 0.5 / fy - 0.5], [0.0, 0.0, 1.0]])
        image, A = cv2.resize(image, size, interpolation=cv2.INTER_AREA), A @ S
    flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    return cv2.warpAffine(image, A, (out_size[1], out_size[0]), flags=flags, borderMode=cv2.BORDER_CONSTANT)


def apply(A: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(..., 2) points through A."""
    return xy @ A[:, :2].T + A[:, 2]


def invert(A: np.ndarray) -> np.ndarray:
    return cv2.invertAffineTransform(A)


def scaled(A: np.ndarray, factor: float) -> np.ndarray:
    """A followed by a change of resolution by `factor` (pixel centres at integers)."""
    out = A * factor
    out[:, 2] += 0.5 * factor - 0.5
    return out
