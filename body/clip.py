"""The clip format: the project's interchange format, and what `rewind track` reads.

A clip is a directory:

    rig.json            both cameras' models and their camera-to-device extrinsics
                        (`rewind.rig/1`, see body.cameras)
    poses.json          {"format": "rewind.poses/1", "fps": 30.0,
                         "frames": [{"timestamp": s, "T_world_left": 4x4,
                                     "T_world_right": 4x4}, ...]}
    left.mp4, right.mp4 the stereo images as videos, or
    left/, right/       one image per frame (sorted by name: PNG or JPEG)
    keypoints2d.json    optional: {"format": "rewind.keypoints2d/1", "names": [56],
                         "views": ["left", "right"],
                         "frames": [[56 x [u, v, confidence]] per view] per frame}
                        a keypoint not detected is [0, 0, 0]; keypoints of another
                        estimator's layout (COCO 17, COCO-WholeBody 133, Sapiens 308,
                        `body.layouts`) go without "names", their layout named as
                        "layout" or detected from the count
    gt.json             optional: a keypoint sequence file with "identity"

Images are optional when keypoints2d.json is present. Loading checks every file and
says which file and field is wrong.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from body import skeleton
from body.cameras import StereoRig, load_rig, save_rig
from body.keypoint_file import KeypointFileError, KeypointSequence, load_keypoints, save_keypoints
from body.layouts import LAYOUTS, LayoutError, detect_layout

POSES_FORMAT = "rewind.poses/1"
KEYPOINTS2D_FORMAT = "rewind.keypoints2d/1"
VIEWS = ("left", "right")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


class ClipError(ValueError):
    """A malformed clip; the message names the file and the field."""


@dataclass(frozen=True)
class Clip:
    root: Path
    rig: StereoRig
    fps: float
    timestamps: np.ndarray  # (T,)
    camera_poses: np.ndarray  # (T, 2, 4, 4) camera-to-world, [left, right]
    keypoints2d: np.ndarray | None  # (T, 2, 56, 3) u, v, confidence
    gt: KeypointSequence | None
    images: dict[str, Path] | None  # view -> video file or frame folder

    def __len__(self) -> int:
        return len(self.timestamps)

    def frames(self, view: str):
        """Iterate the images of one view as (H, W, 3) uint8 BGR arrays."""
        import cv2

        if self.images is None:
            raise ClipError(f"{self.root}: the clip has no images")
        source = self.images[view]
        if source.is_dir():
            for path in _frame_files(source):
                yield cv2.imread(str(path), cv2.IMREAD_COLOR)
            return
        video = cv2.VideoCapture(str(source))
        try:
            while True:
                ok, frame = video.read()
                if not ok:
                    return
                yield frame
        finally:
            video.release()


# -- writing -------------------------------------------------------------------------


def write_clip(
    root: str | Path,
    rig: StereoRig,
    camera_poses: np.ndarray,
    fps: float,
    keypoints2d: np.ndarray | None = None,
    gt: KeypointSequence | None = None,
    images: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write a clip directory. images: view -> (T, H, W, 3) uint8 BGR, written as MP4.

    The clip is written whole: clip files of an earlier clip in `root` that this one
    does not have (its videos, image folders, keypoints2d.json, gt.json) are removed, so
    that they never mix with the new ones. Other files are left alone."""
    import shutil

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    stale = [f"{v}.mp4" for v in VIEWS] * (images is None) + list(VIEWS) + (
        ["keypoints2d.json"] * (keypoints2d is None) + ["gt.json"] * (gt is None))
    for name in stale:
        path = root / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
    save_rig(rig, root / "rig.json")
    write_poses(root / "poses.json", camera_poses, np.arange(len(camera_poses)) / fps, fps)
    if keypoints2d is not None:
        _write_json(
            root / "keypoints2d.json",
            {
                "format": KEYPOINTS2D_FORMAT,
                "names": list(skeleton.KEYPOINT_NAMES),
                "views": list(VIEWS),
                "frames": np.round(keypoints2d, 3).tolist(),
            },
        )
    if gt is not None:
        save_keypoints(root / "gt.json", gt)
    if images is not None:
        for view in VIEWS:
            write_video(root / f"{view}.mp4", images[view], fps)
    return root


def write_poses(path: Path, camera_poses: np.ndarray, timestamps: np.ndarray, fps: float) -> None:
    """poses.json: (T, 2, 4, 4) camera-to-world poses [left, right] at `timestamps` (s)."""
    frames = [
        {"timestamp": float(t), "T_world_left": p[0].tolist(), "T_world_right": p[1].tolist()}
        for t, p in zip(timestamps, camera_poses)
    ]
    _write_json(path, {"format": POSES_FORMAT, "fps": float(fps), "frames": frames})


def write_video(path: Path, frames: np.ndarray, fps: float) -> None:
    import cv2

    height, width = frames.shape[1:3]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    if not writer.isOpened():
        raise RuntimeError(f"{path}: OpenCV cannot write MP4 here")
    for frame in frames:
        writer.write(frame)
    writer.release()


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data))
    tmp.replace(path)


# -- reading -------------------------------------------------------------------------


def load_clip(root: str | Path) -> Clip:
    root = Path(root)
    if not root.is_dir():
        raise ClipError(f"{root}: not a clip directory")
    for name in ("rig.json", "poses.json"):
        if not (root / name).is_file():
            raise ClipError(f"{root / name}: missing (every clip needs rig.json and poses.json)")
    try:
        rig = load_rig(root / "rig.json")
    except ValueError as e:
        raise ClipError(f"{root / 'rig.json'}: {e}") from None
    fps, timestamps, poses = _read_poses(root / "poses.json")
    keypoints2d = _read_keypoints2d(root / "keypoints2d.json", len(poses)) if (root / "keypoints2d.json").exists() else None
    gt = None
    if (root / "gt.json").exists():
        try:
            gt = load_keypoints(root / "gt.json")
        except KeypointFileError as e:
            raise ClipError(str(e)) from None
        if len(gt) != len(poses):
            raise ClipError(f"{root / 'gt.json'}: keypoints: {len(gt)} frames, but poses.json has {len(poses)}")
    images = _find_images(root, len(poses))
    if images is None and keypoints2d is None:
        raise ClipError(f"{root}: no images (left.mp4/right.mp4 or left/ and right/) and no keypoints2d.json")
    return Clip(root, rig, fps, timestamps, poses, keypoints2d, gt, images)


def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ClipError(f"{path}: not valid JSON ({e})") from None


def _read_poses(path: Path) -> tuple[float, np.ndarray, np.ndarray]:
    data = _load_json(path)
    if not isinstance(data, dict) or data.get("format") != POSES_FORMAT:
        raise ClipError(f"{path}: format: expected {POSES_FORMAT!r}")
    fps = data.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise ClipError(f"{path}: fps: expected a positive number, got {fps!r}")
    frames = data.get("frames")
    if not isinstance(frames, list) or not frames:
        raise ClipError(f"{path}: frames: expected a non-empty list")
    timestamps = np.empty(len(frames))
    poses = np.empty((len(frames), 2, 4, 4))
    for k, frame in enumerate(frames):
        if not isinstance(frame, dict):
            raise ClipError(f"{path}: frames[{k}]: expected an object")
        t = frame.get("timestamp")
        if isinstance(t, bool) or not isinstance(t, (int, float)):
            raise ClipError(f"{path}: frames[{k}].timestamp: expected seconds, got {t!r}")
        timestamps[k] = t
        for v, view in enumerate(VIEWS):
            poses[k, v] = _pose_matrix(frame.get(f"T_world_{view}"), f"{path}: frames[{k}].T_world_{view}")
    if (np.diff(timestamps) <= 0).any():
        k = int(np.argmax(np.diff(timestamps) <= 0)) + 1
        raise ClipError(f"{path}: frames[{k}].timestamp: timestamps must increase")
    return float(fps), timestamps, poses


def _pose_matrix(value: Any, where: str) -> np.ndarray:
    try:
        m = np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError):
        m = None
    if m is None or m.shape != (4, 4) or not np.isfinite(m).all():
        raise ClipError(f"{where}: expected a finite 4x4 matrix")
    if not np.allclose(m[3], [0, 0, 0, 1]) or not np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-4):
        raise ClipError(f"{where}: not a rigid transform (rotation + translation, last row 0 0 0 1)")
    return m


def _read_keypoints2d(path: Path, frames: int) -> np.ndarray:
    """(T, 2, 56, 3) in the toolkit's layout, from the file's own layout (`body.layouts`)."""
    data = _load_json(path)
    if not isinstance(data, dict) or data.get("format") != KEYPOINTS2D_FORMAT:
        raise ClipError(f"{path}: format: expected {KEYPOINTS2D_FORMAT!r}")
    if "names" in data and data["names"] != list(skeleton.KEYPOINT_NAMES):
        raise ClipError(f"{path}: names: expected the 56 names of the toolkit's layout, in order (keypoints of "
                        f"another layout go without names, with \"layout\": one of {', '.join(LAYOUTS)})")
    if data.get("views") != list(VIEWS):
        raise ClipError(f"{path}: views: expected {list(VIEWS)}")
    try:
        kp = np.asarray(data.get("frames"), dtype=np.float64)
    except (ValueError, TypeError):
        raise ClipError(f"{path}: frames: expected T x 2 x K x 3 numbers (K keypoints of one layout)") from None
    if kp.ndim != 4 or kp.shape[0] != frames or kp.shape[1] != 2 or kp.shape[3] != 3:
        raise ClipError(f"{path}: frames: expected {frames} x 2 x 56 x 3 (one per pose; K x 3 for K keypoints of "
                        f"another layout), got shape {kp.shape}")
    try:
        layout = detect_layout(kp.shape[2], "rewind" if "names" in data else data.get("layout"))
    except LayoutError as e:
        raise ClipError(f"{path}: layout: {e}") from None
    if not np.isfinite(kp).all():
        raise ClipError(f"{path}: frames[{int(np.argwhere(~np.isfinite(kp))[0, 0])}]: not finite")
    if ((kp[..., 2] < 0) | (kp[..., 2] > 1)).any():
        raise ClipError(f"{path}: frames[{int(np.argwhere((kp[..., 2] < 0) | (kp[..., 2] > 1))[0, 0])}]: "
                        "confidence outside [0, 1]")
    mapped = layout.to_rewind(kp)
    mapped[mapped[..., 2] <= 0] = 0.0  # a keypoint not detected is [0, 0, 0]
    return mapped


def _frame_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


def _find_images(root: Path, frames: int) -> dict[str, Path] | None:
    import cv2

    found = {}
    for view in VIEWS:
        video, folder = root / f"{view}.mp4", root / view
        if video.is_file():
            capture = cv2.VideoCapture(str(video))
            count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else -1
            capture.release()
            if count < 0:
                raise ClipError(f"{video}: not a readable video")
            found[view] = video
        elif folder.is_dir():
            count = len(_frame_files(folder))
            found[view] = folder
        else:
            continue
        if count != frames:
            raise ClipError(f"{found[view]}: {count} frames, but poses.json has {frames}")
    if not found:
        return None
    if len(found) == 1:
        missing = next(v for v in VIEWS if v not in found)
        raise ClipError(f"{root}: images of the {missing} view are missing ({missing}.mp4 or {missing}/)")
    return found
