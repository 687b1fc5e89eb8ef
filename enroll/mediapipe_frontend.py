"""MediaPipe Holistic as the photo front-end: the person's 56 keypoints with scores, their
metric 3D landmarks and their mask, from one photo.

Finding the person: Holistic runs on the whole photo; when it finds nobody (a small or
bent-over person is often missed by its detector, which sees the photo at 224 pixels),
on overlapping crops of it, keeping the most visible person. It then runs again on the
box around that person's landmarks, grown by `BOX_MARGIN`, and keeps this pass where it
finds the person, as it sees them larger.

Keypoints (the `mediapipe_holistic75` layout of `body.layouts`): shoulders, elbows,
wrists, hips, knees and ankles are BlazePose's own; the head is the mid-point of the
ears and the neck that of the shoulders (both at weight 0.5, as for COCO), the toe is
BlazePose's foot index (the tip of the foot, weight 0.8); the fingers are Holistic's
hand landmarks, which carry no score of their own and take their wrist's. A body
keypoint's score is BlazePose's visibility.

3D landmarks: BlazePose's world landmarks (metres, origin between the hips, axes of the
camera that sees the person's crop), turned onto the photo camera's axes by the
rotation from its optical axis to the ray through the hips, so that they can be compared
with a fitted body in the photo camera's frame.
"""

from __future__ import annotations

import contextlib
import os
import threading
import warnings
from functools import lru_cache

import cv2
import numpy as np
import torch

from body import skeleton
from body.geometry import ray_rotation
from body.layouts import LAYOUTS
from enroll.frontends import NoPersonError, PhotoEstimate

BOX_MARGIN = 0.25  # of the landmarks' box's longer side, on each side
CROP_SHARE = 0.6  # the side of the search crops, as a share of the photo's
MASK_THRESHOLD = 0.5
_LAYOUT = LAYOUTS["mediapipe_holistic75"]


def _landmarks(landmarks, width: int, height: int, x0: float, y0: float) -> np.ndarray:
    """(N, 3) u, v in photo pixels and visibility, from landmarks normalised to a crop of
    `width` x `height` at (x0, y0)."""
    return np.array([[p.x * width + x0, p.y * height + y0, p.visibility] for p in landmarks.landmark])


@contextlib.contextmanager
def _quiet():
    """MediaPipe's native graph logs set-up chatter straight to file descriptor 2 (and
    protobuf a deprecation warning): hidden while the graph is built and first run."""
    os.environ.setdefault("GLOG_minloglevel", "2")
    stderr = os.dup(2)
    try:
        with open(os.devnull, "w") as null, warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(stderr, 2)
        os.close(stderr)


class MediaPipeFrontEnd:
    def __init__(self) -> None:
        with _quiet():
            import mediapipe as mp

            self._holistic = mp.solutions.holistic.Holistic(static_image_mode=True, model_complexity=1,
                                                            enable_segmentation=True)
            self._holistic.process(np.zeros((64, 64, 3), dtype=np.uint8))  # builds the graph
        self._lock = threading.Lock()  # one graph: one photo at a time

    @classmethod
    def shared(cls) -> MediaPipeFrontEnd:
        return _shared()

    def _run(self, image: np.ndarray, box: tuple[int, int, int, int]):
        """Holistic on the crop `box` (x0, y0, x1, y1; may reach outside the photo, padded
        black) -> (result, box) or None when it finds nobody."""
        x0, y0, x1, y1 = box
        h, w = image.shape[:2]
        pad = max(0, -x0, -y0, x1 - w, y1 - h)
        padded = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT) if pad else image
        crop = np.ascontiguousarray(padded[y0 + pad:y1 + pad, x0 + pad:x1 + pad, ::-1])
        with self._lock, warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # protobuf's deprecation notice, per result
            result = self._holistic.process(crop)
        return None if result.pose_landmarks is None else (result, box)

    def _search(self, image: np.ndarray):
        h, w = image.shape[:2]
        found = self._run(image, (0, 0, w, h))
        if found is None:
            side = int(round(CROP_SHARE * max(w, h)))
            starts = lambda n: sorted({0, (n - side) // 2, n - side}) if n > side else [0]
            candidates = [self._run(image, (x, y, x + side, y + side)) for y in starts(h) for x in starts(w)]
            candidates = [c for c in candidates if c is not None]
            if not candidates:
                raise NoPersonError("MediaPipe found no person")
            found = max(candidates, key=lambda c: np.mean([p.visibility for p in c[0].pose_landmarks.landmark]))
        result, (x0, y0, x1, y1) = found
        points = _landmarks(result.pose_landmarks, x1 - x0, y1 - y0, x0, y0)
        lo, hi = points[:, :2].min(0), points[:, :2].max(0)
        centre, half = (lo + hi) / 2, (hi - lo).max() * (0.5 + BOX_MARGIN)
        box = tuple(int(round(v)) for v in (*(centre - half), *(centre + half)))
        return self._run(image, box) or found

    def estimate(self, image: np.ndarray, focal_px: float | None = None) -> PhotoEstimate:
        """(H, W, 3) uint8 BGR -> keypoints (56, 3), 3D landmarks (56, 3) and the mask.
        `focal_px` (default: the photo's longer side) turns the 3D landmarks onto the
        photo camera's axes."""
        height, width = image.shape[:2]
        result, (x0, y0, x1, y1) = self._search(image)
        cw, ch = x1 - x0, y1 - y0
        body = _landmarks(result.pose_landmarks, cw, ch, x0, y0)
        hands = []
        for side, hand in (("left", result.left_hand_landmarks), ("right", result.right_hand_landmarks)):
            wrist_score = body[_LAYOUT.names.index(f"{side}_wrist"), 2]
            if hand is None:
                hands.append(np.zeros((21, 3)))
            else:
                points = np.array([[p.x * cw + x0, p.y * ch + y0, wrist_score] for p in hand.landmark])
                hands.append(points)
        keypoints = _LAYOUT.to_rewind(np.concatenate([body, *hands]))
        keypoints[:, 2] = np.clip(keypoints[:, 2], 0.0, 1.0)

        world = np.array([[p.x, p.y, p.z] for p in result.pose_world_landmarks.landmark])
        i = skeleton.INDEX
        hips = keypoints[[i["left_hip"], i["right_hip"]], :2].mean(0)
        f = focal_px or float(max(width, height))
        ray = np.array([hips[0] - (width - 1) / 2, hips[1] - (height - 1) / 2, f])
        world = world @ ray_rotation(torch.as_tensor(ray, dtype=torch.float64)).numpy().T
        landmarks3d = _LAYOUT.positions_to_rewind(np.concatenate([world, np.full((42, 3), np.nan)]))

        mask = None
        if result.segmentation_mask is not None:
            mask = np.zeros((height, width), dtype=bool)
            crop_mask = result.segmentation_mask >= MASK_THRESHOLD
            # the part of the crop inside the photo
            sx0, sy0, sx1, sy1 = max(0, x0), max(0, y0), min(width, x1), min(height, y1)
            mask[sy0:sy1, sx0:sx1] = crop_mask[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0]
        return PhotoEstimate(keypoints, None, landmarks3d, mask)


@lru_cache(maxsize=1)
def _shared() -> MediaPipeFrontEnd:
    return MediaPipeFrontEnd()
