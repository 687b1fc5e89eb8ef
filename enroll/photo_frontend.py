"""2D keypoints and relative depth of the person in a photo, from the photo network
(`vision`), for photos without sidecar files.

Finding the person is the network's own first pass: it sees the whole photo
letterboxed, and the box around its person mask and confident keypoints (grown by a
margin) is the crop of the second pass, which the third refines the same way. The last pass gives the
keypoints with their scores, and a depth map and person mask that are pasted back into
the photo's frame (NaN off the person).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from enroll.frontends import NoPersonError
from vision import crops
from vision.checkpoint import load_checkpoint
from vision.inference import Detector

SHIPPED = Path(__file__).resolve().parents[1] / "vision" / "checkpoints" / "photo.pt"
MIN_SCORE = 0.2  # keypoints below this score are reported with score 0 (not seen)
BOX_SCORE = 0.1  # keypoints at least this sure place the person's box
MIN_MASK_SHARE = 0.01  # a person mask smaller than this share of the photo gives no depth
BOX_MARGIN = 1.25
MIN_BOX_KEYPOINTS = 4
REFINEMENTS = 2


class PhotoFrontEnd:
    def __init__(self, detector: Detector, min_score: float = MIN_SCORE) -> None:
        if not detector.config.dense:
            raise ValueError("the photo front-end needs a dense (depth and mask) network")
        self.detector = detector
        self.min_score = min_score

    @classmethod
    def load(cls, path: str | Path = SHIPPED) -> PhotoFrontEnd:
        return _load(Path(path))

    def estimate(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(H, W, 3) uint8 BGR -> keypoints (56, 3) [u, v, score] in its pixels and
        relative depth (H, W) float32, NaN off the person (None without a person mask)."""
        size = self.detector.config.input_size
        height, width = image.shape[:2]
        A = crops.whole_image(width, height, size)
        result = self.detector.detect_crop(image, A)
        for _ in range(REFINEMENTS):
            points = _person_points(result, BOX_SCORE)
            if len(points) < MIN_BOX_KEYPOINTS:
                raise NoPersonError(f"no person found (no person mask and {len(points)} keypoints above score "
                                    f"{self.min_score})")
            centre, box = crops.person_box(points, np.ones(len(points), dtype=bool), size[0] / size[1], BOX_MARGIN)
            A = crops.crop_transform(centre, box, size)
            result = self.detector.detect_crop(image, A)
        kp = result["keypoints"].copy()
        kp[kp[:, 2] < self.min_score, 2] = 0.0
        # maps of the output grid -> the photo: A_out maps photo pixels to output cells
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        depth = cv2.warpAffine(result["depth"], result["A_out"], (width, height), flags=flags)
        mask = cv2.warpAffine(result["mask"], result["A_out"], (width, height), flags=flags) >= 0.5
        if mask.mean() < MIN_MASK_SHARE:  # no trustworthy outline of the person: no depth
            return kp, None
        return kp, np.where(mask, depth, np.nan).astype(np.float32)


def _person_points(result: dict, min_score: float) -> np.ndarray:
    """(M, 2) photo pixels that belong to the person: those of the predicted mask (its
    outline matters more than a few keypoints on a person the crop cut), and the
    confident keypoints."""
    cells = np.argwhere(result["mask"] >= 0.5)[:, ::-1].astype(np.float64)  # (x, y) output cells
    kp = result["keypoints"]
    return np.concatenate([crops.apply(crops.invert(result["A_out"]), cells), kp[kp[:, 2] >= min_score, :2]])


@lru_cache(maxsize=2)
def _load(path: Path) -> PhotoFrontEnd:
    if not path.is_file():
        raise FileNotFoundError(f"no photo front-end checkpoint {path} (scripts/train_frontends.sh trains it)")
    model, info = load_checkpoint(path)
    return PhotoFrontEnd(Detector(model), info.get("min_score", MIN_SCORE))
