"""The photo front-ends: what finds the person in a photo that has no sidecar files, and
gives their 2D keypoints with scores and, where it can, a 3D cue and their mask.

- `mediapipe` (the default where installed): MediaPipe Holistic, BlazePose's 33 body
  landmarks with metric 3D "world" landmarks, 21 landmarks per hand and the person's
  segmentation (`enroll.mediapipe_frontend`). It is trained on real photos.
- `network`: the toolkit's own photo network, trained on synthetic renders only
  (`enroll.photo_frontend`): keypoints and a relative depth map.

`auto` picks the first available of `PREFERENCE`: on the real-photo benchmark
(`benchmarks/enrolment_real.py`) MediaPipe is far ahead.
"""

from __future__ import annotations

import importlib.util
import logging
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

PREFERENCE = ("mediapipe", "network")
log = logging.getLogger(__name__)


class NoPersonError(ValueError):
    """The front-end found no person in the photo."""


@dataclass(frozen=True)
class PhotoEstimate:
    keypoints: np.ndarray  # (56, 3) u, v (pixels), score in [0, 1]
    depth: np.ndarray | None = None  # (H, W) relative depth, NaN off the person
    landmarks3d: np.ndarray | None = None  # (56, 3) metres, camera axes, NaN where unknown
    mask: np.ndarray | None = None  # (H, W) bool, the person


def available(name: str) -> bool:
    if name == "mediapipe":
        return importlib.util.find_spec("mediapipe") is not None
    return name in PREFERENCE


@lru_cache(maxsize=1)
def best_available() -> str:
    name = next(name for name in PREFERENCE if available(name))
    if name != PREFERENCE[0]:
        log.warning("MediaPipe is not installed (pip install --no-deps mediapipe==0.10.14): photos without "
                    "sidecars fall back to the photo network, which is far less accurate on real photos")
    return name


def estimate(name: str, image: np.ndarray, focal_px: float | None = None) -> PhotoEstimate:
    """(H, W, 3) uint8 BGR photo (with its focal length in pixels, where known) -> the
    person found by front-end `name`; NoPersonError when there is none."""
    if name == "mediapipe":
        from enroll.mediapipe_frontend import MediaPipeFrontEnd

        return MediaPipeFrontEnd.shared().estimate(image, focal_px)
    if name == "network":
        from enroll.photo_frontend import PhotoFrontEnd

        keypoints, depth = PhotoFrontEnd.load().estimate(image)
        return PhotoEstimate(keypoints, depth)
    raise ValueError(f"front-end {name!r}: expected one of {', '.join(PREFERENCE)}")
