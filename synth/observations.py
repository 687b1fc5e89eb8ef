"""What the head-mounted cameras observe of the keypoints, and a 2D detector's output.

Visibility = inside the camera's field of view and not hidden by the body. Self-occlusion
comes from the rendered depth map when a clip is rendered (`synth.visibility`), or, for
keypoint-level data made on the fly, from a capsule model of the body: a keypoint is
hidden when the ray from the camera to it passes through a limb or torso capsule that
does not contain the keypoint itself.

The detector model (`DetectorNoise`) turns true 2D keypoints into what a heatmap
network reports: pixel noise that grows towards the image-circle edge (where fisheye
distortion is strongest) and for hidden keypoints, dropouts, and a confidence that
falls with occlusion and distortion. Its parameters are meant to be calibrated against
the real image front-end.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from body import skeleton
from body.cameras import StereoRig

_I = skeleton.INDEX
# Occluder capsules (from, to, radius as a fraction of standing height); the torso
# runs from the neck to the hip midpoint (None = midpoint of the hips).
CAPSULES: tuple[tuple[str, str | None, float], ...] = (
    ("neck", None, 0.065),
    ("left_shoulder", "left_elbow", 0.025),
    ("right_shoulder", "right_elbow", 0.025),
    ("left_elbow", "left_wrist", 0.02),
    ("right_elbow", "right_wrist", 0.02),
    ("left_hip", "left_knee", 0.035),
    ("right_hip", "right_knee", 0.035),
    ("left_knee", "left_ankle", 0.025),
    ("right_knee", "right_ankle", 0.025),
)
# A ray may graze capsules this close to its keypoint (m): the keypoint's own limb.
_OWN_LIMB_M = 0.06


def capsule_occlusion(camera_centres: np.ndarray, keypoints: np.ndarray, height_m: float) -> np.ndarray:
    """Keypoints hidden by the body's capsules.

    camera_centres: (T, V, 3) world positions of the cameras; keypoints: (T, 56, 3).
    Returns (T, V, 56) bool.
    """
    hips = 0.5 * (keypoints[:, _I["left_hip"]] + keypoints[:, _I["right_hip"]])
    a = np.stack([keypoints[:, _I[s]] for s, _, _ in CAPSULES], axis=1)  # (T, C, 3)
    b = np.stack([hips if e is None else keypoints[:, _I[e]] for _, e, _ in CAPSULES], axis=1)
    radius = np.array([r for _, _, r in CAPSULES]) * height_m
    # rays from each camera to each keypoint, stopping short of the keypoint itself
    p0 = camera_centres[:, :, None, None, :]  # (T, V, 1, 1, 3)
    p1 = keypoints[:, None, :, None, :]  # (T, 1, 56, 1, 3)
    dist_ray = _segment_distance(p0, p1, a[:, None, None], b[:, None, None])  # (T, V, 56, C)
    dist_kp = _point_segment_distance(keypoints[:, :, None, :], a[:, None], b[:, None])  # (T, 56, C)
    blocks = (dist_ray < radius) & (dist_kp[:, None] > radius + _OWN_LIMB_M)
    return blocks.any(axis=-1)


def _point_segment_distance(p, a, b):
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _segment_distance(p0, p1, q0, q1):
    """Distance between segments [p0, p1] and [q0, q1], broadcast over leading axes
    (closest points by clamped parameters, Ericson's Real-Time Collision Detection)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = np.sum(d1 * d1, -1), np.sum(d2 * d2, -1)
    f, c, b = np.sum(d2 * r, -1), np.sum(d1 * r, -1), np.sum(d1 * d2, -1)
    denom = np.maximum(a * e - b * b, 1e-12)
    s = np.clip((b * f - c * e) / denom, 0, 1)
    t = np.clip((b * s + f) / np.maximum(e, 1e-12), 0, 1)
    s = np.clip((b * t - c) / np.maximum(a, 1e-12), 0, 1)
    return np.linalg.norm((p0 + s[..., None] * d1) - (q0 + t[..., None] * d2), axis=-1)


@dataclass(frozen=True)
class DetectorNoise:
    pixel_sigma: float = 1.0  # px, 2D noise at the image centre
    edge_sigma: float = 2.5  # px added at the image-circle edge, growing with (r / R)^2
    occluded_sigma: float = 6.0  # px added when the keypoint is hidden
    dropout: float = 0.02  # probability that a visible keypoint is missed
    occluded_dropout: float = 0.35  # probability that a hidden keypoint is missed
    confidence: float = 0.95  # typical confidence of a clear, central keypoint
    edge_confidence_drop: float = 0.35  # lost at the image-circle edge
    occluded_confidence_drop: float = 0.5  # lost when hidden
    confidence_jitter: float = 0.05

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    def apply(
        self,
        uv: np.ndarray,
        in_view: np.ndarray,
        occluded: np.ndarray,
        rig: StereoRig,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """True pixels (T, V, 56, 2), in-view and occluded masks (T, V, 56) ->
        detections (T, V, 56, 3) as [u, v, confidence]; a missed keypoint is [0, 0, 0]."""
        centre = np.array([[(c.width - 1) / 2, (c.height - 1) / 2] for c in rig.cameras])  # (V, 2)
        circle = np.array([0.5 * min(c.width, c.height) for c in rig.cameras])  # (V,)
        edge = np.clip(np.linalg.norm(uv - centre[:, None], axis=-1) / circle[:, None], 0, 1) ** 2
        hidden = occluded.astype(float)
        sigma = self.pixel_sigma + self.edge_sigma * edge + self.occluded_sigma * hidden
        noisy = uv + rng.normal(size=uv.shape) * sigma[..., None]
        conf = (
            self.confidence
            - self.edge_confidence_drop * edge
            - self.occluded_confidence_drop * hidden
            + rng.normal(scale=self.confidence_jitter, size=edge.shape)
        )
        missed = rng.random(edge.shape) < np.where(occluded, self.occluded_dropout, self.dropout)
        detected = in_view & ~missed
        out = np.concatenate([noisy, np.clip(conf, 0.01, 1.0)[..., None]], axis=-1)
        out[~detected] = 0.0
        return out


def observe(
    rig: StereoRig,
    camera_poses: np.ndarray,
    keypoints: np.ndarray,
    height_m: float,
    noise: DetectorNoise,
    rng: np.random.Generator,
    occluded: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Everything the cameras see of `keypoints (T, 56, 3)` from `camera_poses (T, 2, 4, 4)`.

    `occluded (T, 2, 56)` from a rendered depth test, when there is one; otherwise the
    capsule model decides. Returns uv (T, 2, 56, 2), in_view, occluded, visible
    (T, 2, 56) and detections (T, 2, 56, 3).
    """
    uv, in_view = rig.project_world(keypoints, camera_poses)
    if occluded is None:
        occluded = capsule_occlusion(camera_poses[..., :3, 3], keypoints, height_m)
    occluded = occluded & in_view
    detections = noise.apply(uv, in_view, occluded, rig, rng)
    return {"uv": uv, "in_view": in_view, "occluded": occluded, "visible": in_view & ~occluded,
            "detections": detections}
