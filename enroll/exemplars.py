"""Choosing the exemplar poses of a profile from the fitted photos."""

from __future__ import annotations

import numpy as np

NUM_EXEMPLARS = 10


def most_diverse(poses: np.ndarray, count: int = NUM_EXEMPLARS) -> np.ndarray:
    """Indices of `count` of the canonical poses `(N, 56, 3)` that spread widest: greedy
    farthest-point selection under mean keypoint distance, starting from the pose
    farthest from the mean. All indices (in order) when N <= count."""
    n = len(poses)
    if n <= count:
        return np.arange(n)
    flat = poses.reshape(n, -1, 3)
    distance = np.linalg.norm(flat[:, None] - flat[None], axis=-1).mean(-1)  # (N, N)
    chosen = [int(np.linalg.norm(flat - flat.mean(0), axis=-1).mean(-1).argmax())]
    nearest = distance[chosen[0]].copy()
    while len(chosen) < count:
        pick = int(nearest.argmax())
        chosen.append(pick)
        nearest = np.minimum(nearest, distance[pick])
    return np.sort(np.array(chosen))
