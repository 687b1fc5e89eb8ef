"""A clip from one's own recording: the stereo frames (two folders or two videos), the
trajectory of the headset (TUM, `body.trajectory`) and its rig.

Frame times come from the file names when they are numbers (seconds, or nanoseconds as
EuRoC and ROS write them when above 1e12), else from the frame rate (a video's own, or
the one given) starting at the trajectory's first pose; `time_offset` moves them onto
the trajectory's clock. The frames are resampled to the clip's rate (the nearest frame
to each tick), each frame's camera poses interpolated from the trajectory; frames
before the trajectory starts or after it ends are left out.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from body.cameras import StereoRig, save_rig
from body.clip import IMAGE_SUFFIXES, VIEWS, load_clip, write_poses
from body.trajectory import Trajectory

NANOSECONDS_ABOVE = 1e12
# A head-worn rig looks down, and a standing or sitting wearer's head is this high: what
# a trajectory in a gravity-aligned, Z-up world with the floor at z = 0 shows.
HEAD_HEIGHT_M = (0.5, 2.5)


class RecordingError(ValueError):
    """A recording that cannot become a clip; the message says which input and why."""


@dataclass(frozen=True)
class Frames:
    """One view's frames: image files of a folder, or the frames of a video."""

    source: Path
    files: tuple[Path, ...] | None  # None for a video
    times: np.ndarray | None  # from the file names, else None
    count: int
    rate: float | None  # a video's frame rate

    def image(self, k: int) -> np.ndarray:
        import cv2

        if self.files is not None:
            image = cv2.imread(str(self.files[k]), cv2.IMREAD_COLOR)
        else:
            video = cv2.VideoCapture(str(self.source))
            video.set(cv2.CAP_PROP_POS_FRAMES, k)
            ok, image = video.read()
            video.release()
            image = image if ok else None
        if image is None:
            raise RecordingError(f"{self.files[k] if self.files is not None else self.source}: frame {k} is not a "
                                 "readable image")
        return image

    def images(self, keep: np.ndarray):
        """Yield the frames whose indices are in `keep` (increasing), in order."""
        import cv2

        if self.files is not None:
            for k in keep:
                yield self.image(int(k))
            return
        wanted, video = set(int(k) for k in keep), cv2.VideoCapture(str(self.source))
        try:
            for k in range(int(keep[-1]) + 1):
                ok, image = video.read()
                if not ok:
                    raise RecordingError(f"{self.source}: frame {k} cannot be decoded")
                if k in wanted:
                    yield image
        finally:
            video.release()


def read_frames(path: str | Path, view: str) -> Frames:
    import cv2

    path = Path(path)
    if path.is_dir():
        files = tuple(sorted((p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=_name_order))
        if not files:
            raise RecordingError(f"--{view} {path}: no PNG or JPEG images")
        return Frames(path, files, _name_times(files), len(files), None)
    if not path.is_file():
        raise RecordingError(f"--{view} {path}: no such folder or video")
    video = cv2.VideoCapture(str(path))
    count, rate = int(video.get(cv2.CAP_PROP_FRAME_COUNT)), video.get(cv2.CAP_PROP_FPS)
    video.release()
    if count <= 0:
        raise RecordingError(f"--{view} {path}: not a readable video (or a folder of frames)")
    return Frames(path, None, None, count, rate if rate > 0 else None)


def _name_order(path: Path):
    try:
        return (0, float(path.stem), path.name)
    except ValueError:
        return (1, 0.0, path.name)


def _name_times(files: tuple[Path, ...]) -> np.ndarray | None:
    try:
        numbers = np.array([float(p.stem) for p in files])
    except ValueError:
        return None
    return numbers * 1e-9 if numbers.max() > NANOSECONDS_ABOVE else numbers


def frame_times(frames: Frames, start: float, frame_rate: float | None, view: str) -> np.ndarray:
    """Each frame's time on the trajectory's clock, before the time offset."""
    if frames.times is not None:
        return frames.times
    rate = frame_rate or frames.rate
    if rate is None:
        raise RecordingError(f"--{view} {frames.source}: the frame names are not times; give --frame-rate")
    return start + np.arange(frames.count) / rate


def resample(times: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the frames nearest to each tick of `fps` from the first frame on,
    leaving out ticks with no frame within half a tick."""
    if len(times) == 1:
        return np.zeros(1, dtype=int)
    ticks = np.arange(times[0], times[-1] + 0.5 / fps, 1.0 / fps)
    nearest = np.clip(np.searchsorted(times, ticks), 1, len(times) - 1)
    nearest = np.where(np.abs(times[nearest - 1] - ticks) <= np.abs(times[nearest] - ticks), nearest - 1, nearest)
    near = np.abs(times[nearest] - ticks) <= 0.5 / fps
    return np.unique(nearest[near])


def camera_poses(trajectory: Trajectory, times: np.ndarray, rig: StereoRig, of: str, max_gap: float,
                 floor_z: float) -> np.ndarray:
    """(T, 2, 4, 4) camera-to-world poses [left, right] at `times`, from a trajectory of
    the left camera ("left") or of the rig's device frame ("device"); the floor moved to z = 0."""
    poses = trajectory.at(times, max_gap)
    poses[:, 2, 3] -= floor_z
    T_device_left, T_device_right = np.array(rig.T_device_left), np.array(rig.T_device_right)
    device = poses if of == "device" else poses @ np.linalg.inv(T_device_left)
    return np.stack([device @ T_device_left, device @ T_device_right], axis=1)


def check_world(poses: np.ndarray) -> list[str]:
    """Warnings when the poses do not look like a head-worn rig in a gravity-aligned,
    Z-up world with the floor at z = 0."""
    warnings = []
    look_up = float(np.median(poses[:, 0, 2, 2]))  # world z of the left optical axis
    if look_up > 0:
        warnings.append(f"the cameras look up in this world (optical axis z = {look_up:+.2f} on average): the "
                        "trajectory's world must be gravity-aligned with Z up, as SLAM with an IMU gives")
    height = float(np.median(poses[:, 0, 2, 3]))
    if not HEAD_HEIGHT_M[0] <= height <= HEAD_HEIGHT_M[1]:
        warnings.append(f"the cameras are {height:.2f} m above the floor on average: the floor must be at z = 0 "
                        "(--floor-z gives its height in the trajectory's world)")
    return warnings


def check_size(frames: Frames, rig: StereoRig, view: str) -> None:
    camera = rig.cameras[VIEWS.index(view)]
    height, width = frames.image(0).shape[:2]
    if (width, height) != (camera.width, camera.height):
        raise RecordingError(f"--{view} {frames.source}: the images are {width}x{height} px, but the rig's {view} "
                             f"camera is calibrated at {camera.width}x{camera.height}; make the rig for this size "
                             f"(rewind rig make CALIBRATION --image-size {width}x{height}) or resize the images")


def write_frames(frames: Frames, keep: np.ndarray, folder: Path) -> None:
    """The kept frames as `folder`/000000.png ... (image files are copied as they are)."""
    import cv2

    folder.mkdir(parents=True)
    if frames.files is not None:
        for n, k in enumerate(keep):
            source = frames.files[int(k)]
            shutil.copyfile(source, folder / f"{n:06d}{source.suffix.lower()}")
        return
    for n, image in enumerate(frames.images(keep)):
        cv2.imwrite(str(folder / f"{n:06d}.png"), image)


def make_clip(left: str | Path, right: str | Path, trajectory: Trajectory, rig: StereoRig, out: str | Path,
              trajectory_of: str, fps: float = 30.0, frame_rate: float | None = None, time_offset: float = 0.0,
              floor_z: float = 0.0, max_gap: float = 0.1) -> dict:
    """Write the clip directory `out` (which must not exist); returns a summary with
    the frames kept and any warnings about the world frame."""
    out = Path(out)
    if out.exists():
        raise RecordingError(f"--out {out}: already exists (a clip is written into a new folder)")
    views = {view: read_frames(path, view) for view, path in zip(VIEWS, (left, right))}
    if views["left"].count != views["right"].count:
        raise RecordingError(f"--left has {views['left'].count} frames and --right {views['right'].count}: "
                             "the two views' frames must pair up")
    start = float(trajectory.timestamps[0])
    times = {view: frame_times(f, start, frame_rate, view) + time_offset for view, f in views.items()}
    if (np.diff(times["left"]) <= 0).any():
        k = int(np.argmax(np.diff(times["left"]) <= 0)) + 1
        raise RecordingError(f"--left: frame {k} is not later than frame {k - 1}: frame times must increase")
    period = float(np.median(np.diff(times["left"]))) if len(times["left"]) > 1 else 1.0 / fps
    if period > 1.5 / fps:
        raise RecordingError(f"the recording has {1 / period:.1f} frames per second, fewer than --fps {fps:g}; give "
                             f"--fps {1 / period:.3g} to keep its rate (the shipped models were trained at 30)")
    apart = np.abs(times["left"] - times["right"])
    if (apart > period / 2).any():
        k = int(np.argmax(apart > period / 2))
        raise RecordingError(f"frame {k}: the left and right frames are {apart[k]:.3f} s apart: the views' frames "
                             "must pair up in time")
    for view, frames in views.items():
        check_size(frames, rig, view)
    # SLAM starts after the cameras and may stop before them: frames it misses are left out
    inside = np.flatnonzero(trajectory.covers(times["left"]))
    if not len(inside):
        raise RecordingError(f"no frame lies within the trajectory: the frames span {times['left'][0]:.3f} to "
                             f"{times['left'][-1]:.3f} s, the trajectory {start:.3f} to "
                             f"{trajectory.timestamps[-1]:.3f} s (--time-offset moves the frames)")
    keep = inside[resample(times["left"][inside], fps)]
    poses = camera_poses(trajectory, times["left"][keep], rig, trajectory_of, max_gap, floor_z)
    out.mkdir(parents=True)
    try:
        save_rig(rig, out / "rig.json")
        write_poses(out / "poses.json", poses, times["left"][keep], fps)
        for view, frames in views.items():
            write_frames(frames, keep, out / view)
        clip = load_clip(out)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)  # no half-written clip is left behind
        raise
    return {"out": str(out), "frames": len(clip), "fps": fps, "recorded_frames": views["left"].count,
            "outside_trajectory": views["left"].count - len(inside),
            "seconds": round(float(times["left"][keep[-1]] - times["left"][keep[0]]), 3),
            "warnings": check_world(poses)}
