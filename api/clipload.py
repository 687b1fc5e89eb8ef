"""Turning a /track request's uploads into a clip, in a worker process of its own.

Parsing a 60 MB keypoints2d.json holds the GIL for seconds, and zip unpacking and clip
loading allocate in proportion to what was sent: in a separate process none of it can
stall the event loop (`/health` keeps answering) and its memory is never the server's.
Every step is bounded before it allocates: JSON by `api.jsonlimits`, zip entries by
their declared and their actual size against a per-entry cap (a frame of the rig's size)
and a budget per request, image frames by their header's size against the rig's.

The uploads lie in `ROOT/uploads/<field>`; the clip is assembled in `ROOT/clip/`.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import zipfile
import zlib
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from api.imagesize import image_size
from api.jsonlimits import JsonRefused, check, loads
FRAME_SUFFIXES = (".png", ".jpg", ".jpeg")
MAX_FRAME_PIXELS = 2**24  # a camera of the rig: bounds every frame decode
_COPY_CHUNK = 1 << 20


class Refused(Exception):
    """A request the clip cannot be made from: an HTTP status and a message without paths."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(status, detail)
        self.status, self.detail = status, detail


@dataclass(frozen=True)
class ClipLimits:
    max_json_bytes: int
    max_unpacked_bytes: int
    max_clip_frames: int


def prepare_clip(root: Path, limits: ClipLimits):
    """The clip of `root`'s uploads (a body.clip.Clip), or Refused."""
    from body.cameras import StereoRig
    from body.clip import ClipError, load_clip

    uploads, clip = root / "uploads", root / "clip"
    clip.mkdir()
    for field in ("rig", "poses", "keypoints2d"):
        if (uploads / field).is_file():
            data = (uploads / field).read_bytes()
            try:
                check(data, limits.max_json_bytes)
            except JsonRefused as e:
                raise Refused(413 if len(data) > limits.max_json_bytes else 422, f"{field}.json: {e}") from None
            (uploads / field).rename(clip / f"{field}.json")
    try:
        rig_data = loads((clip / "rig.json").read_bytes(), limits.max_json_bytes)
    except JsonRefused as e:
        raise Refused(422, f"rig.json: {e}") from None
    except FileNotFoundError:
        raise Refused(422, "rig.json: missing (every clip needs rig.json and poses.json)") from None
    try:
        rig = StereoRig.from_dict(rig_data, prefix="rig.json: ")
    except (ValueError, TypeError, KeyError) as e:
        raise Refused(422, str(e)) from None
    for view in ("left", "right"):
        camera = getattr(rig, view)
        if camera.width * camera.height > MAX_FRAME_PIXELS:
            raise Refused(422, f"rig.json: the {view} camera is {camera.width} x {camera.height}: at most "
                               f"{MAX_FRAME_PIXELS} pixels per frame")
    budget = limits.max_unpacked_bytes
    for view in ("left", "right"):
        source = uploads / view
        if source.is_file():
            camera = getattr(rig, view)
            size = (camera.width, camera.height)
            with open(source, "rb") as f:
                head = f.read(4)
            if head == b"PK\x03\x04":
                budget -= _unpack(source, clip / view, view, size, limits.max_clip_frames, budget)
            else:
                _check_video(source, view, size, limits.max_clip_frames)
                source.rename(clip / f"{view}.mp4")
    try:
        loaded = load_clip(clip)
    except ClipError as e:
        raise Refused(422, str(e).replace(f"{clip}/", "").replace(str(clip), "the clip")) from None
    if len(loaded) > limits.max_clip_frames:
        raise Refused(413, f"{len(loaded)} frames: at most {limits.max_clip_frames} per request")
    return loaded


def _check_video(path: Path, view: str, size: tuple[int, int], max_frames: int) -> None:
    """A video's frame size and count from its header, before a frame is decoded."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            raise Refused(422, f"{view}: not a readable video")
        found = (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        capture.release()
    if found != size:
        raise Refused(422, f"{view}: frames are {found[0]} x {found[1]}, the rig's {view} camera is {size[0]} x {size[1]}")
    if frames > max_frames:
        raise Refused(413, f"{view}: {frames} frames: at most {max_frames} per request")


def _unpack(source: Path, folder: Path, view: str, size: tuple[int, int], max_frames: int, budget: int) -> int:
    """A zip of frames into `folder`: every entry a PNG or JPEG of the rig's size, none
    larger than such a frame can be, all together within `budget` bytes; returns the
    bytes unpacked."""
    import cv2
    import numpy as np

    entry_cap = 4 * size[0] * size[1] + 2**16  # raw pixels and headers: no PNG or JPEG of this size is larger
    folder.mkdir()
    try:
        with zipfile.ZipFile(source) as archive:
            entries = [i for i in archive.infolist() if not i.is_dir()]
            if len(entries) > max_frames:
                raise Refused(413, f"{view}: {len(entries)} frames in the zip: at most {max_frames} per request")
            declared = sum(i.file_size for i in entries)
            if declared > budget:
                raise Refused(413, f"{view}: the zip unpacks to {declared} bytes, more than this request's "
                                   f"{budget} left")
            for k, info in enumerate(entries):
                name = Path(info.filename).name  # never a path from the archive
                suffix = Path(name).suffix.lower()
                if suffix not in FRAME_SUFFIXES:
                    raise Refused(422, f"{view}: {name} in the zip is not a PNG or JPEG frame")
                if info.file_size > entry_cap:
                    raise Refused(413, f"{view}: {name} unpacks to {info.file_size} bytes, more than a "
                                       f"{size[0]} x {size[1]} frame can hold")
                data = _read_entry(archive, info, info.file_size, view, name)
                found = image_size(data)
                if found is None:
                    raise Refused(422, f"{view}: {name} in the zip is not a readable PNG or JPEG")
                if found != size:
                    raise Refused(422, f"{view}: {name} is {found[0]} x {found[1]}, the rig's {view} camera is "
                                       f"{size[0]} x {size[1]}")
                # the size is right, so decoding is bounded; a frame that does not decode is refused here,
                # not met by the tracker
                if cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_8) is None:
                    raise Refused(422, f"{view}: {name} in the zip does not decode")
                (folder / f"{k:06d}{suffix}").write_bytes(data)
    # RuntimeError: an encrypted entry; NotImplementedError: an unknown compression
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, NotImplementedError, RuntimeError, EOFError) as e:
        raise Refused(422, f"{view}: not a readable zip ({e})") from None
    return declared


def _read_entry(archive: zipfile.ZipFile, info: zipfile.ZipInfo, limit: int, view: str, name: str) -> bytes:
    """An entry's bytes, never more than it declared (zipfile stops there and checks the
    CRC, so data that would unpack to more is refused as a bad zip; this guards that)."""
    with archive.open(info) as entry:
        data = entry.read(limit + 1)
    if len(data) > limit:
        raise Refused(413, f"{view}: {name} unpacks to more than the {limit} bytes it declares")
    return data


class ClipLoader:
    """A pool of worker processes running `prepare_clip`; `start` starts (and warms up) one."""

    def __init__(self, processes: int) -> None:
        self._processes, self._lock = processes, threading.Lock()
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self) -> ProcessPoolExecutor:
        pool = ProcessPoolExecutor(self._processes, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_warm)
        pool.submit(os.getpid)  # starts a worker now, not on the first request
        return pool

    def start(self) -> None:
        with self._lock:
            self._pool = self._pool or self._new_pool()

    def load(self, root: Path, limits: ClipLimits):
        self.start()
        pool = self._pool
        try:
            return pool.submit(prepare_clip, root, limits).result()
        except BrokenProcessPool:  # a worker died (killed for memory?): a fault, and a fresh pool for the next
            with self._lock:
                if self._pool is pool:
                    self._pool = self._new_pool()
            raise

    def close(self) -> None:
        with self._lock:
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None


def _warm() -> None:
    import importlib

    from body.processes import exit_with_parent

    exit_with_parent()  # a server killed by a signal leaves no decoders running
    importlib.import_module("body.clip")  # torch and the camera models: seconds, paid before the first request
