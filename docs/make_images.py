"""Regenerate the README's pictures from the synthetic world.

    python docs/make_images.py
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import cv2
import numpy as np

from cli.main import main as rewind

HERE = Path(__file__).resolve().parent / "images"


def main() -> None:
    HERE.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        clip, photos = Path(tmp) / "clip", Path(tmp) / "photos"
        rewind(["synth", "clip", "--out", str(clip), "--seconds", "1", "--identity-seed", "4"])
        rewind(["synth", "photos", "--out", str(photos), "--identity-seed", "4"])
        from body.clip import load_clip

        loaded = load_clip(clip)
        frame = 20
        views = [list(loaded.frames(v))[frame] for v in ("left", "right")]
        cv2.imwrite(str(HERE / "stereo_pair.jpg"), np.concatenate(views, axis=1), [cv2.IMWRITE_JPEG_QUALITY, 85])
        photo = cv2.imread(str(photos / "photo-03.jpg"))
        cv2.imwrite(str(HERE / "enrolment_photo.jpg"), cv2.resize(photo, (240, 320)), [cv2.IMWRITE_JPEG_QUALITY, 85])
        # a frame of `rewind track --viz` on the shipped sample clip
        sample = Path(__file__).resolve().parents[1] / "samples" / "clip"
        video = Path(tmp) / "viz.mp4"
        rewind(["track", str(sample), "--out", str(Path(tmp) / "result.json"), "--profile", str(sample / "gt.json"),
                "--viz", str(video)])
        capture = cv2.VideoCapture(str(video))
        capture.set(cv2.CAP_PROP_POS_FRAMES, 90)
        ok, image = capture.read()
        # `enroll --report` from the photos alone (no sidecars: the default front-end), first 5 photos
        from cli.enroll_cmd import main as enroll

        first = Path(tmp) / "first"
        first.mkdir()
        for k in range(5):
            (first / f"photo-0{k}.jpg").write_bytes((photos / f"photo-0{k}.jpg").read_bytes())
        height = json.loads((photos / "gt.json").read_text())["identity"]["height_m"]
        enroll(["--photos", str(first), "--height", f"{height:.3f}", "--store", str(Path(tmp) / "store"), "--iterations", "500",
                "--report", str(HERE / "enrolment_report.jpg")])
        cv2.imwrite(str(HERE / "tracking.jpg"), image, [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"wrote {HERE}/stereo_pair.jpg, enrolment_photo.jpg, tracking.jpg and enrolment_report.jpg")


if __name__ == "__main__":
    main()
