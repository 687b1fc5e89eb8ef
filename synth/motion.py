"""A body motion on the Anny rig: what every motion source produces and the world consumes.

Rotations are Anny's "local-ref" deltas (see `body.models.anny_model`): per bone, a
rotation about its head in world-aligned axes, relative to its parent. At the reference
pose the axes are: +X the body's left, +Y its back, +Z up (the body faces -Y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import roma
import torch


@dataclass(frozen=True)
class Motion:
    rotations: np.ndarray  # (T, J, 3, 3) per-bone local-ref rotations
    translation: np.ndarray  # (T, 3) root displacement from the rest placement, metres
    fps: float = 30.0

    def __len__(self) -> int:
        return len(self.rotations)

    def window(self, start: int, stop: int) -> Motion:
        return Motion(self.rotations[start:stop], self.translation[start:stop], self.fps)


class JointChannels:
    """Per-bone rotation vectors (T, J, 3) in world-aligned axes, addressed by bone name.

    Procedural sources write small angle channels here; for the modest angles they use,
    adding rotation vectors on one bone is a good stand-in for composing rotations.
    """

    def __init__(self, joint_names: tuple[str, ...], frames: int) -> None:
        self.names = joint_names
        self.index = {n: i for i, n in enumerate(joint_names)}
        self.rotvec = np.zeros((frames, len(joint_names), 3))

    def add(self, bone: str, axis: np.ndarray | tuple[float, float, float], angle) -> None:
        """Rotate `bone` about the world-aligned `axis` by `angle` radians (scalar or (T,))."""
        axis = np.asarray(axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        self.rotvec[:, self.index[bone]] += np.asarray(angle, dtype=np.float64).reshape(-1, 1) * axis

    def rotations(self) -> np.ndarray:
        """(T, J, 3, 3)."""
        return roma.rotvec_to_rotmat(torch.as_tensor(self.rotvec)).numpy()


def smooth_noise(rng: np.random.Generator, frames: int, fps: float, period_s: float, scale: float = 1.0) -> np.ndarray:
    """(T,) band-limited noise: random values every `period_s` seconds joined by a
    cubic spline, so procedural motion wanders without jitter."""
    from scipy.interpolate import CubicSpline

    knots = max(2, int(np.ceil(frames / fps / period_s)) + 2)
    t_knots = np.arange(knots) * period_s
    values = rng.normal(scale=scale, size=knots)
    return CubicSpline(t_knots, values)(np.arange(frames) / fps)


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)
