"""Choosing the exemplar poses of a profile from the fitted photos: never a photo whose
fit is an outlier, and among the others the poses that spread widest."""

from __future__ import annotations

import numpy as np

from body.identity import NUM_EXEMPLARS

OUTLIER_SPREADS = 3.0  # robust standard deviations above the median that make an outlier
MIN_SPREAD = 0.5  # the spread, at least this share of the median: an outlier lies at 2.5 times
# the median at least, so that among near-equal values (a MAD near 0) a small difference is none


def outliers(values: np.ndarray) -> np.ndarray:
    """(N,) -> (N,) bool: the values more than OUTLIER_SPREADS robust standard deviations
    (1.4826 x the median absolute deviation, at least MIN_SPREAD x the median) above the
    median. Values at or below the median never are, so most photos always remain."""
    values = np.asarray(values, dtype=np.float64)
    median = np.median(values)
    spread = max(1.4826 * np.median(np.abs(values - median)), MIN_SPREAD * abs(median))
    return values > median + OUTLIER_SPREADS * spread


def most_diverse(poses: np.ndarray, count: int = NUM_EXEMPLARS) -> np.ndarray:
    """Indices of `count` of the canonical poses `(N, 56, 3)` that spread widest: greedy
    farthest-point selection under mean keypoint distance, starting from the most typical
    pose (the least mean distance to the others; the pose farthest from the mean is the
    likeliest failed fit). All indices (in order) when N <= count."""
    n = len(poses)
    if n <= count:
        return np.arange(n)
    flat = poses.reshape(n, -1, 3)
    distance = np.linalg.norm(flat[:, None] - flat[None], axis=-1).mean(-1)  # (N, N)
    chosen = [int(distance.mean(1).argmin())]
    nearest = distance[chosen[0]].copy()
    while len(chosen) < count:
        pick = int(nearest.argmax())
        chosen.append(pick)
        nearest = np.minimum(nearest, distance[pick])
    return np.sort(np.array(chosen))


def choose_exemplars(poses: np.ndarray, residual_px: np.ndarray, prior_distance: np.ndarray,
                     count: int = NUM_EXEMPLARS) -> tuple[np.ndarray, np.ndarray]:
    """The exemplars among the photos' canonical poses `(N, 56, 3)`, and the photos left
    out as outliers: by their fit's 2D residual or by their pose's distance to the pose
    prior (`enroll.body_prior.BodyPrior.pose_distance`). Both as sorted indices."""
    outlier = outliers(residual_px) | outliers(prior_distance)
    usable = np.flatnonzero(~outlier)
    return usable[most_diverse(poses[usable], count)], np.flatnonzero(outlier)
