"""Rotation geometry the motion sources share: orthonormal frames and the smallest
rotation between directions (retargeting bodies and hands), and interpolation between
frames (resampling captures, retiming motions)."""

from __future__ import annotations

import numpy as np
import roma
import torch
from scipy.spatial.transform import Rotation


def axis_rotations(axis: int, radians: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations by `radians` (T,) about one coordinate axis (0, 1, 2: x, y, z)."""
    c, s = np.cos(radians), np.sin(radians)
    i, k = (axis + 1) % 3, (axis + 2) % 3
    m = np.zeros((len(radians), 3, 3))
    m[:, axis, axis] = 1.0
    m[:, i, i] = c
    m[:, k, k] = c
    m[:, i, k] = -s
    m[:, k, i] = s
    return m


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


def interpolate_frames(rotations: np.ndarray, i0: np.ndarray, i1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(n, J, 3, 3) rotations a fraction `w` (n,) of the way from frame `i0` to frame `i1`
    of `rotations` (T, J, 3, 3), per joint along the shortest arc (slerp), in one batch.
    Where w is 0 the frame `i0` is copied bit-exact, and so are joints that never move
    (most of a retargeted body's 104 bones)."""
    out = rotations[i0]
    moving = np.flatnonzero((rotations != rotations[:1]).any(axis=(0, 2, 3)))
    r0 = torch.as_tensor(out[:, moving])
    relative = r0.transpose(-1, -2) @ torch.as_tensor(rotations[i1][:, moving])
    step = roma.rotmat_to_rotvec(relative) * torch.as_tensor(w, dtype=r0.dtype)[:, None, None]
    slerped = (r0 @ roma.rotvec_to_rotmat(step)).numpy()
    out[:, moving] = np.where((w == 0)[:, None, None, None], out[:, moving], slerped)
    return out
