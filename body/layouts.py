"""Whole-body keypoint layouts of external estimators, mapped onto the toolkit's 56: what
enrolment's photo sidecars and a clip's keypoints2d.json read.

Supported: the toolkit's own 56 (`rewind`), COCO 17, COCO-WholeBody 133, Sapiens
(Goliath) 308 and MediaPipe Holistic 75 (BlazePose's 33 body landmarks, then 21 per
hand, left then right). Each target keypoint is the mean of one or more source keypoints; the
score of a mean is the smallest of its sources'. Some correspondences are approximate
(the head is between the ears, the neck between the shoulders for COCO); those carry a
weight below 1, which the fit multiplies into the score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from body import skeleton

COCO17 = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
          "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
          "right_knee", "left_ankle", "right_ankle")
_FEET = ("left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel")
# a hand of 21 in the COCO-WholeBody order: wrist, then each finger base to tip
_FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def _hand21(side: str) -> tuple[str, ...]:
    return (f"{side}_hand_wrist",) + tuple(name for f in _FINGERS for name in skeleton.KEYPOINT_NAMES
                                           if name.startswith(f"{side}_{f}_"))


COCO_WHOLEBODY133 = COCO17 + _FEET + tuple(f"face_{k}" for k in range(68)) + _hand21("left") + _hand21("right")


def _goliath_hand(side: str) -> tuple[str, ...]:
    # Goliath lists each finger tip first, then towards the palm, then the wrist
    ours = [name for f in _FINGERS for name in skeleton.KEYPOINT_NAMES if name.startswith(f"{side}_{f}_")]
    return tuple(name for k in range(5) for name in reversed(ours[4 * k:4 * k + 4])) + (f"{side}_wrist",)


SAPIENS308 = (COCO17[:9] + COCO17[11:] + _FEET + _goliath_hand("right") + _goliath_hand("left")
              + ("left_olecranon", "right_olecranon", "left_cubital_fossa", "right_cubital_fossa",
                 "left_acromion", "right_acromion", "neck")
              + tuple(f"face_{k}" for k in range(308 - 70)))

# BlazePose's 33 body landmarks, in its order
BLAZEPOSE33 = ("nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
               "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right") + COCO17[5:11] + (
    "left_pinky", "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb") + COCO17[11:] + (
    "left_heel", "right_heel", "left_foot_index", "right_foot_index")
MEDIAPIPE_HOLISTIC75 = BLAZEPOSE33 + _hand21("left") + _hand21("right")


@dataclass(frozen=True)
class Layout:
    name: str
    names: tuple[str, ...]
    # target keypoint -> (source names, weight); targets left out have score 0
    sources: dict[str, tuple[tuple[str, ...], float]]

    @property
    def size(self) -> int:
        return len(self.names)

    def to_rewind(self, points: np.ndarray) -> np.ndarray:
        """(..., K, 3) u, v, score in this layout -> (..., 56, 3) in the toolkit's layout."""
        out = np.zeros((*points.shape[:-2], skeleton.NUM_KEYPOINTS, 3))
        for target, rows, weight in self._rows(points):
            out[..., target, :2] = rows[..., :2].mean(axis=-2)
            out[..., target, 2] = weight * rows[..., 2].min(axis=-1)
        return out

    def positions_to_rewind(self, positions: np.ndarray) -> np.ndarray:
        """(..., K, D) positions in this layout -> (..., 56, D), NaN where the layout has no
        source."""
        out = np.full((*positions.shape[:-2], skeleton.NUM_KEYPOINTS, positions.shape[-1]), np.nan)
        for target, rows, _ in self._rows(positions):
            out[..., target, :] = rows.mean(axis=-2)
        return out

    def _rows(self, points: np.ndarray):
        index = {n: i for i, n in enumerate(self.names)}
        for target, (sources, weight) in self.sources.items():
            yield skeleton.INDEX[target], points[..., [index[s] for s in sources], :], weight


def _body_sources(neck: tuple[str, ...], neck_weight: float) -> dict:
    sources = {"head": (("left_ear", "right_ear"), 0.5), "neck": (neck, neck_weight)}
    for side in ("left", "right"):
        for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle"):
            sources[f"{side}_{part}"] = ((f"{side}_{part}",), 1.0)
    return sources


def _with_feet(sources: dict, toe: tuple[str, ...] = ("big_toe", "small_toe")) -> dict:
    return sources | {f"{s}_toe": (tuple(f"{s}_{t}" for t in toe), 0.8) for s in ("left", "right")}


def _with_fingers(sources: dict) -> dict:
    fingers = {n: ((n,), 1.0) for n in skeleton.KEYPOINT_NAMES[16:]}
    return sources | fingers


LAYOUTS = {
    "rewind": Layout("rewind", skeleton.KEYPOINT_NAMES, {n: ((n,), 1.0) for n in skeleton.KEYPOINT_NAMES}),
    "coco17": Layout("coco17", COCO17, _body_sources(("left_shoulder", "right_shoulder"), 0.5)),
    "coco_wholebody133": Layout("coco_wholebody133", COCO_WHOLEBODY133,
                                _with_fingers(_with_feet(_body_sources(("left_shoulder", "right_shoulder"), 0.5)))),
    "sapiens308": Layout("sapiens308", SAPIENS308, _with_fingers(_with_feet(_body_sources(("neck",), 0.8)))),
    # BlazePose's foot index is the tip of the foot, as the toe keypoint
    "mediapipe_holistic75": Layout("mediapipe_holistic75", MEDIAPIPE_HOLISTIC75, _with_fingers(_with_feet(
        _body_sources(("left_shoulder", "right_shoulder"), 0.5), ("foot_index",)))),
}
_BY_SIZE = {layout.size: layout for layout in LAYOUTS.values()}


class LayoutError(ValueError):
    """Keypoints in no supported layout."""


def detect_layout(count: int, name: str | None = None) -> Layout:
    """The layout of `count` keypoints (or the one named)."""
    if name is not None:
        if name not in LAYOUTS:
            raise LayoutError(f"unknown keypoint layout {name!r}; supported: {', '.join(LAYOUTS)}")
        layout = LAYOUTS[name]
        if layout.size != count:
            raise LayoutError(f"layout {name} has {layout.size} keypoints, the file gives {count}")
        return layout
    if count not in _BY_SIZE:
        sizes = ", ".join(f"{l.size} ({l.name})" for l in LAYOUTS.values())
        raise LayoutError(f"{count} keypoints match no supported layout; expected {sizes}")
    return _BY_SIZE[count]
