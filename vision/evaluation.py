"""2D keypoint errors and PCK of a heatmap network's detections."""

from __future__ import annotations

import numpy as np

from body import skeleton

PCK_PIXELS = (5.0, 10.0)  # egocentric views: thresholds in the rig's pixels
PCK_BOX = (0.05, 0.1, 0.2)  # photos: thresholds as a share of the person box's longer side


def keypoint_errors(pred: np.ndarray, true: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(N, K, 2+) detections, (N, K, 2) truth, (N, K) mask -> (M,) pixel errors of the
    valid keypoints."""
    return np.linalg.norm(pred[..., :2] - true, axis=-1)[valid]


def summary(pred: np.ndarray, true: np.ndarray, valid: np.ndarray, scale: np.ndarray | None = None,
            thresholds=PCK_PIXELS) -> dict[str, float]:
    """Mean and median error and PCK over all, body and hand keypoints. With `scale`
    (N,), errors are divided by it per item first (box-normalised PCK)."""
    error = np.linalg.norm(pred[..., :2] - true, axis=-1)
    if scale is not None:
        error = error / scale[:, None]
    out: dict[str, float] = {}
    parts = {"all": slice(None), "body": list(skeleton.BODY), "hands": list(skeleton.LEFT_FINGERS + skeleton.RIGHT_FINGERS)}
    for name, part in parts.items():
        e = error[:, part][valid[:, part]]
        out[f"{name}_mean"] = float(e.mean()) if e.size else float("nan")
        out[f"{name}_median"] = float(np.median(e)) if e.size else float("nan")
        for t in thresholds:
            out[f"{name}_pck@{t:g}"] = float((e <= t).mean()) if e.size else float("nan")
    return out
