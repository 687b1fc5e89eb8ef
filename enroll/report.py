"""The enrolment report: every photo with the fitted body's keypoints drawn over it
(green skeleton) beside the keypoints it was fitted to (red dots), and the outline of
the person's mask where the front-end gave one (yellow)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from body import skeleton

THUMB_HEIGHT = 360


def draw_report(photos, projected: np.ndarray, path: str | Path, columns: int = 5) -> Path:
    """photos: enroll.photos.Photo list; projected (N, 56, 2) fitted keypoints in pixels."""
    tiles = []
    for photo, fitted in zip(photos, np.asarray(projected)):
        image = cv2.imread(str(photo.path))  # as displayed: cv2 applies the EXIF orientation
        width = round(image.shape[1] * THUMB_HEIGHT / image.shape[0])
        image = cv2.resize(image, (width, THUMB_HEIGHT), interpolation=cv2.INTER_AREA)
        scale = THUMB_HEIGHT / photo.height  # the fit's pixels may be those of a reduced decode
        fitted = fitted * scale
        if photo.mask is not None:
            mask = cv2.resize(photo.mask.astype(np.uint8), (width, THUMB_HEIGHT), interpolation=cv2.INTER_NEAREST)
            outline, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(image, outline, -1, (40, 220, 230), 1, cv2.LINE_AA)
        for a, b in skeleton.GRAPH_EDGES:
            cv2.line(image, tuple(np.round(fitted[a]).astype(int)), tuple(np.round(fitted[b]).astype(int)),
                     (60, 220, 60), 1, cv2.LINE_AA)
        for u, v, score in photo.keypoints:
            if score > 0:
                cv2.circle(image, (round(u * scale), round(v * scale)), 2, (40, 40, 230), -1, cv2.LINE_AA)
        cv2.putText(image, photo.path.name, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(image)
    width = max(t.shape[1] for t in tiles)
    rows = math.ceil(len(tiles) / columns)
    sheet = np.zeros((rows * THUMB_HEIGHT, min(columns, len(tiles)) * width, 3), np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * THUMB_HEIGHT:(r + 1) * THUMB_HEIGHT, c * width:c * width + tile.shape[1]] = tile
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), sheet):
        raise OSError(f"could not write the report image {path}")
    return path
