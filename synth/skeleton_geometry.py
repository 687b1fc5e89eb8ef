"""Rest-pose geometry that retargeting bodies (`synth.retarget`) and hands
(`synth.hands`) share: orthonormal frames and the smallest rotation between directions."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def frame(primary: np.ndarray, lateral: np.ndarray) -> np.ndarray | None:
    """(3, 3) orthonormal columns: lateral (made orthogonal), primary x lateral, primary;
    None when the two directions are (nearly) parallel or either is zero."""
    n = np.linalg.norm(primary)
    if n < 1e-12:
        return None
    p = primary / n
    x = lateral - np.dot(lateral, p) * p
    m = np.linalg.norm(x)
    if m < 1e-6 * max(np.linalg.norm(lateral), 1e-12) or m < 1e-12:
        return None
    x /= m
    return np.stack([x, np.cross(p, x), p], axis=1)


def smallest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation turning direction a onto direction b (both non-zero)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), np.dot(a, b)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        ortho = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return Rotation.from_rotvec(np.pi * ortho / np.linalg.norm(ortho)).as_matrix()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()
