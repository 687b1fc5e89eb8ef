"""Calibrating the synthetic detector to the image front-end.

The denoisers learn from simulated detections (`synth.observations.DetectorNoise`). To
track well from images they must learn from detections as bad as the front-end's own,
so the noise model's parameters are fitted to what the front-end does on rendered
frames it never trained on: its 2D errors (a Gaussian core growing towards the image
circle's edge and under occlusion, wider on the fingers, plus a share of gross errors),
how often it misses a keypoint that is in view, and its confidences.

Inputs everywhere: detections (N, 2, 56, 3) [u, v, confidence] with misses as zeros,
the true uv (N, 2, 56, 2), in_view and occluded (N, 2, 56), and the rig.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from body import skeleton
from body.cameras import StereoRig
from synth.observations import DetectorNoise

MEDIAN_TO_SIGMA = 1 / np.sqrt(2 * np.log(2))  # median radius of a 2D Gaussian = 1.1774 sigma
OUTLIER_SIGMAS = 4.0  # errors beyond this many core sigmas count as gross errors
_EDGE_BINS = 5


def edge_factor(uv: np.ndarray, rig: StereoRig) -> np.ndarray:
    """(N, 2, K, 2) pixels -> (N, 2, K) (r / R)^2 clipped to [0, 1], as the noise model uses it."""
    centre = np.array([[(c.width - 1) / 2, (c.height - 1) / 2] for c in rig.cameras])
    circle = np.array([0.5 * min(c.width, c.height) for c in rig.cameras])
    return np.clip(np.linalg.norm(uv - centre[:, None], axis=-1) / circle[:, None], 0, 1) ** 2


def measure(detections: np.ndarray, uv: np.ndarray, in_view: np.ndarray, occluded: np.ndarray,
            rig: StereoRig) -> dict[str, float]:
    """What the front-end does, in the noise model's terms (px, rates, confidences)."""
    detected = detections[..., 2] > 0
    error = np.linalg.norm(detections[..., :2] - uv, axis=-1)
    finger = np.zeros(skeleton.NUM_KEYPOINTS, dtype=bool)
    finger[skeleton.NUM_BODY:] = True
    clear, hidden = in_view & ~occluded, in_view & occluded
    out = {
        "keypoints_in_view": int(in_view.sum()),
        "dropout_visible_body": float(1 - detected[clear & ~finger].mean()),
        "dropout_visible_fingers": float(1 - detected[clear & finger].mean()),
        "dropout_occluded": float(1 - detected[hidden].mean()) if hidden.any() else float("nan"),
        "false_detections_out_of_view": float(detected[~in_view].mean()) if (~in_view).any() else float("nan"),
    }
    for name, part in (("body", ~finger), ("fingers", finger)):
        for state, mask in (("visible", clear), ("occluded", hidden)):
            e = error[mask & detected & part]
            out[f"error_{name}_{state}_median_px"] = float(np.median(e)) if e.size else float("nan")
            out[f"error_{name}_{state}_mean_px"] = float(e.mean()) if e.size else float("nan")
        c = detections[..., 2][clear & detected & part]
        out[f"confidence_{name}_visible_mean"] = float(c.mean()) if c.size else float("nan")
    return out


def fit_noise(detections: np.ndarray, uv: np.ndarray, in_view: np.ndarray, occluded: np.ndarray, rig: StereoRig,
              base: DetectorNoise = DetectorNoise()) -> DetectorNoise:
    """The `DetectorNoise` whose simulated detections match the front-end's."""
    detected = (detections[..., 2] > 0) & in_view
    finger = np.zeros(in_view.shape, dtype=bool)
    finger[..., skeleton.NUM_BODY:] = True
    edge = edge_factor(uv, rig)
    hidden = occluded & in_view
    error = np.linalg.norm(detections[..., :2] - uv, axis=-1)

    # the Gaussian core: robust sigmas of body keypoints per (edge bin, occlusion), then
    # sigma = pixel + edge_sigma * edge + occluded_sigma * hidden by least squares
    rows, sigmas, weights = [], [], []
    bins = np.quantile(edge[detected & ~finger], np.linspace(0, 1, _EDGE_BINS + 1))
    for state in (False, True):
        for a, b in zip(bins[:-1], bins[1:]):
            mask = detected & ~finger & (hidden == state) & (edge >= a) & (edge <= b)
            if mask.sum() >= 20:
                rows.append([1.0, edge[mask].mean(), float(state)])
                sigmas.append(np.median(error[mask]) * MEDIAN_TO_SIGMA)
                weights.append(np.sqrt(mask.sum()))
    w = np.array(weights)[:, None]
    coef, *_ = np.linalg.lstsq(np.array(rows) * w, np.array(sigmas) * w[:, 0], rcond=None)
    pixel, edge_sigma, occluded_sigma = np.maximum(coef, [0.1, 0.0, 0.0])

    def core(mask):
        return (pixel + edge_sigma * edge[mask] + occluded_sigma * hidden[mask]).clip(0.1)

    hand = detected & finger
    hand_scale = float(np.median(error[hand] * MEDIAN_TO_SIGMA / core(hand))) if hand.any() else 1.0
    scale = np.where(finger, hand_scale, 1.0)
    predicted = (pixel + edge_sigma * edge + occluded_sigma * hidden) * scale
    far = detected & (error > OUTLIER_SIGMAS * predicted)
    outlier_rate = float(far.sum() / detected.sum())
    outlier_sigma = float(np.sqrt((error[far] ** 2).mean() / 2)) if far.any() else 0.0

    # confidences of what was detected: confidence - edge drop * edge - occluded drop * hidden
    X = np.stack([np.ones(detected.sum()), -edge[detected], -hidden[detected].astype(float)], axis=1)
    c = detections[..., 2][detected]
    (confidence, edge_drop, occluded_drop), *_ = np.linalg.lstsq(X, c, rcond=None)
    jitter = float(np.std(c - X @ np.array([confidence, edge_drop, occluded_drop])))

    clear = in_view & ~occluded
    misses = (clear & ~detected).reshape(-1, skeleton.NUM_KEYPOINTS).sum(0)
    chances = clear.reshape(-1, skeleton.NUM_KEYPOINTS).sum(0)
    overall = float(misses.sum() / max(1, chances.sum()))
    # a keypoint seen too rarely to measure gets the overall rate
    per_keypoint = np.where(chances >= 20, misses / np.maximum(chances, 1), overall)
    return dataclasses.replace(
        base,
        pixel_sigma=round(float(pixel), 3), edge_sigma=round(float(edge_sigma), 3),
        occluded_sigma=round(float(occluded_sigma), 3),
        dropout=round(overall, 4),
        occluded_dropout=round(float(1 - detected[hidden].mean()), 4) if hidden.any() else base.occluded_dropout,
        keypoint_dropout=tuple(round(float(r), 4) for r in per_keypoint),
        confidence=round(float(confidence), 4), edge_confidence_drop=round(float(edge_drop), 4),
        occluded_confidence_drop=round(float(occluded_drop), 4), confidence_jitter=round(jitter, 4),
        hand_sigma_scale=round(hand_scale, 3), outlier_rate=round(outlier_rate, 4),
        outlier_sigma=round(outlier_sigma, 2),
    )
