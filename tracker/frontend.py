"""From stereo images to the detections the denoisers read: the egocentric heatmap
network (`vision`) run on both views.

Detections are (..., 2, 56, 3) [u, v, confidence] in the rig's pixels; a keypoint whose
confidence is below the front-end's `min_confidence` is reported missed ([0, 0, 0]), as
a detector drops what it cannot see. Images must have the rig's resolution.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Iterable

import numpy as np

from body.cameras import StereoRig
from vision.checkpoint import load_checkpoint
from vision.inference import Detector

SHIPPED = Path(__file__).resolve().parents[1] / "vision" / "checkpoints" / "ego-real-motion.pt"
MIN_CONFIDENCE = 0.1


class FrontEndError(ValueError):
    """Images the front-end cannot read; the message says why."""


class EgoFrontEnd:
    def __init__(self, detector: Detector, min_confidence: float = MIN_CONFIDENCE) -> None:
        self.detector = detector
        self.min_confidence = min_confidence

    @classmethod
    def load(cls, path: str | Path = SHIPPED) -> EgoFrontEnd:
        return _load(Path(path))

    def detect(self, left: np.ndarray, right: np.ndarray, rig: StereoRig) -> np.ndarray:
        """(N, H, W, 3) uint8 BGR per view -> (N, 2, 56, 3) detections."""
        for name, images, camera in (("left", left, rig.cameras[0]), ("right", right, rig.cameras[1])):
            if images.shape[1:3] != (camera.height, camera.width):
                raise FrontEndError(f"{name} images are {images.shape[2]}x{images.shape[1]} px, but the rig's "
                                    f"{name} camera is {camera.width}x{camera.height}: resize the images, or make "
                                    f"the rig for their size (rewind rig make CALIBRATION --image-size "
                                    f"{images.shape[2]}x{images.shape[1]})")
        return self.detections(self.detector.detect(np.concatenate([left, right])))

    def detections(self, keypoints: np.ndarray) -> np.ndarray:
        """(2N, 56, 3) keypoints of the N left then the N right images -> (N, 2, 56, 3)
        detections, the unsure ones dropped."""
        return self.drop_unsure(keypoints.reshape(2, len(keypoints) // 2, -1, 3).transpose(1, 0, 2, 3)).astype(np.float32)

    def drop_unsure(self, keypoints: np.ndarray) -> np.ndarray:
        """(..., 3) keypoints with those below `min_confidence` set to [0, 0, 0] (a copy)."""
        kp = keypoints.copy()
        kp[kp[..., 2] < self.min_confidence] = 0.0
        return kp

    def detect_stream(self, pairs: Iterable[tuple[np.ndarray, np.ndarray]], rig: StereoRig, batch: int = 16
                      ) -> np.ndarray:
        """Stereo pairs ((H, W, 3), (H, W, 3)) -> (T, 2, 56, 3), `batch` frames at a time."""
        out, left, right = [], [], []
        for l_image, r_image in pairs:
            left.append(l_image)
            right.append(r_image)
            if len(left) == batch:
                out.append(self.detect(np.stack(left), np.stack(right), rig))
                left, right = [], []
        if left:
            out.append(self.detect(np.stack(left), np.stack(right), rig))
        if not out:
            raise FrontEndError("no images")
        return np.concatenate(out)


@lru_cache(maxsize=4)
def _load(path: Path) -> EgoFrontEnd:
    if not path.is_file():
        raise FrontEndError(f"no image front-end checkpoint {path} (scripts/train_frontends.sh trains it)")
    model, info = load_checkpoint(path)
    return EgoFrontEnd(Detector(model), info.get("min_confidence", MIN_CONFIDENCE))
