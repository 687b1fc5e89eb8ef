"""What the head-mounted cameras observe of the keypoints, and a 2D detector's output.

Visibility = inside the camera's field of view and not hidden by the body. Self-occlusion
comes from the rendered depth map when a clip is rendered (`synth.visibility`), or, for
keypoint-level data made on the fly, from the same depth test run against a capsule
model of the body (head, torso, limbs, hands, feet).

The detector model (`DetectorNoise`) turns true 2D keypoints into what a heatmap
network reports: pixel noise that grows towards the image-circle edge (where fisheye
distortion is strongest) and for hidden keypoints, dropouts, and a confidence that
falls with occlusion and distortion. Its parameters are meant to be calibrated against
the real image front-end.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numba
import numpy as np

from body import skeleton
from body.cameras import StereoRig

_I = skeleton.INDEX
# Occluder capsules: (from, to, radius as a share of standing height). Points are
# keypoint names or the derived points of `_landmarks` (torso axis, head centre).
CAPSULES: tuple[tuple[str, str, float], ...] = (
    ("head_centre", "head_centre", 0.055),
    ("neck", "head", 0.03),
    ("shoulders", "mid_spine", 0.075),
    ("mid_spine", "hips", 0.07),
    *(
        (f"{s}_{a}", f"{s}_{b}", r)
        for s in ("left", "right")
        for a, b, r in (
            ("shoulder", "elbow", 0.025),
            ("elbow", "wrist", 0.02),
            ("wrist", "middle_mcp", 0.02),
            ("hip", "knee", 0.04),
            ("knee", "ankle", 0.028),
            ("ankle", "toe", 0.02),
        )
    ),
)
# Samples along each camera-to-keypoint ray at which the capsules are tested.
_RAY_SAMPLES = 10


def _landmarks(keypoints: np.ndarray) -> dict[str, np.ndarray]:
    """(T, 56, 3) -> name -> (T, 3): the keypoints and the derived capsule ends."""
    points = {name: keypoints[:, i] for name, i in _I.items()}
    shoulders = 0.5 * (points["left_shoulder"] + points["right_shoulder"])
    hips = 0.5 * (points["left_hip"] + points["right_hip"])
    points.update(shoulders=shoulders, hips=hips, mid_spine=0.5 * (shoulders + hips),
                  head_centre=points["head"] + 0.6 * (points["head"] - points["neck"]))
    return points


def capsule_occlusion(camera_centres: np.ndarray, keypoints: np.ndarray, height_m: float,
                      tolerance_m: np.ndarray | None = None) -> np.ndarray:
    """Keypoints hidden by a capsule model of the body: the depth test of
    `synth.visibility` with capsules for the mesh. A keypoint is hidden when its ray
    enters a capsule more than its tolerance (how deep the joint lies under the skin,
    `synth.visibility.KEYPOINT_TOLERANCE_M`) before reaching it.

    camera_centres: (T, V, 3) world positions of the cameras; keypoints: (T, 56, 3).
    Returns (T, V, 56) bool.
    """
    from synth.visibility import KEYPOINT_TOLERANCE_M

    tolerance = KEYPOINT_TOLERANCE_M if tolerance_m is None else tolerance_m
    points = _landmarks(keypoints)
    a = np.stack([points[s] for s, _, _ in CAPSULES], axis=1)  # (T, C, 3)
    b = np.stack([points[e] for _, e, _ in CAPSULES], axis=1)
    radius = np.array([r for _, _, r in CAPSULES]) * height_m
    hidden = np.zeros(camera_centres.shape[:2] + keypoints.shape[1:2], dtype=bool)
    _capsule_kernel(np.ascontiguousarray(camera_centres, dtype=np.float64),
                    np.ascontiguousarray(keypoints, dtype=np.float64), np.ascontiguousarray(a, dtype=np.float64),
                    np.ascontiguousarray(b, dtype=np.float64), radius.astype(np.float64),
                    np.asarray(tolerance, dtype=np.float64), _RAY_SAMPLES, hidden)
    return hidden


@numba.njit(cache=True, nogil=True)
def _capsule_kernel(cameras, keypoints, a, b, radius, tolerance, samples, hidden):
    """hidden[t, v, k]: a sample on the ray from camera (t, v) to keypoint (t, k), up to
    tolerance[k] short of it, lies inside a capsule (a, b, radius) of frame t.
    Scalar arithmetic throughout: small temporary arrays would dominate the cost."""
    frames, views = cameras.shape[0], cameras.shape[1]
    count, capsules = keypoints.shape[1], a.shape[1]
    for t in range(frames):
        for v in range(views):
            cx, cy, cz = cameras[t, v, 0], cameras[t, v, 1], cameras[t, v, 2]
            for k in range(count):
                rx, ry, rz = keypoints[t, k, 0] - cx, keypoints[t, k, 1] - cy, keypoints[t, k, 2] - cz
                length = np.sqrt(rx * rx + ry * ry + rz * rz)
                reach = max(0.0, 1.0 - tolerance[k] / max(length, 1e-9))
                found = False
                for j in range(capsules):
                    ax, ay, az = a[t, j, 0], a[t, j, 1], a[t, j, 2]
                    bx, by, bz = b[t, j, 0] - ax, b[t, j, 1] - ay, b[t, j, 2] - az
                    denom = bx * bx + by * by + bz * bz
                    r2 = radius[j] * radius[j]
                    for s in range(samples):
                        f = reach * s / (samples - 1)
                        px, py, pz = cx + f * rx - ax, cy + f * ry - ay, cz + f * rz - az
                        u = 0.0
                        if denom > 1e-12:
                            u = min(1.0, max(0.0, (px * bx + py * by + pz * bz) / denom))
                        dx, dy, dz = px - u * bx, py - u * by, pz - u * bz
                        if dx * dx + dy * dy + dz * dz < r2:
                            found = True
                            break
                    if found:
                        break
                hidden[t, v, k] = found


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
    # what a real network adds (fitted by `tracker.calibration`); the defaults leave it out
    hand_sigma_scale: float = 1.0  # 2D noise of the finger keypoints relative to the body's
    # per keypoint (56), the probability that it is missed when visible, in place of `dropout`:
    # a network misses some keypoints (at the rim of the image circle) far more than others
    keypoint_dropout: tuple[float, ...] | None = None
    outlier_rate: float = 0.0  # share of detections that land far off (a confused limb, a wrong finger)
    outlier_sigma: float = 0.0  # px, the spread of those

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
        finger = np.zeros(uv.shape[-2], dtype=bool)
        finger[skeleton.NUM_BODY:] = True
        sigma = (self.pixel_sigma + self.edge_sigma * edge + self.occluded_sigma * hidden) * np.where(
            finger, self.hand_sigma_scale, 1.0)
        noisy = uv + rng.normal(size=uv.shape) * sigma[..., None]
        conf = (
            self.confidence
            - self.edge_confidence_drop * edge
            - self.occluded_confidence_drop * hidden
            + rng.normal(scale=self.confidence_jitter, size=edge.shape)
        )
        visible_dropout = self.dropout if self.keypoint_dropout is None else np.asarray(self.keypoint_dropout)
        dropout = np.where(occluded, self.occluded_dropout, visible_dropout)
        missed = rng.random(edge.shape) < dropout
        if self.outlier_rate > 0:  # drawn only when modelled, so the default noise stays as it was
            far = rng.random(edge.shape) < self.outlier_rate
            noisy = np.where(far[..., None], uv + rng.normal(size=uv.shape) * self.outlier_sigma, noisy)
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
