"""Checking uploads before anything reads them in full: size, type by file signature,
the declared size of images and arrays, and which sidecar belongs to which photo.

These run in a worker thread (under the queue), reading the request's spooled files."""

from __future__ import annotations

import shutil
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

import numpy as np
from fastapi import HTTPException, UploadFile

from api.imagesize import image_size
from api.jsonlimits import JsonRefused, loads

IMAGE_SIGNATURES = {b"\xff\xd8\xff": ".jpg", b"\x89PNG\r\n\x1a\n": ".png"}
ZIP_SIGNATURE = b"PK\x03\x04"
_VIDEO_BOXES = (b"ftyp",)  # MP4 / MOV: the first box
_HEADER_BYTES = 1 << 20  # a JPEG's size marker may follow large EXIF and ICC segments
MAX_KEYPOINT_VALUE = 1e6  # pixels or scores: no photo is a million pixels across


def base_name(filename: str | None) -> str:
    """The file name a client gave, without any folder (of either path convention)."""
    return PureWindowsPath(PurePosixPath(filename or "").name).name


def photo_key(filename: str | None) -> str:
    """What a photo's sidecars are named after: its name without the image suffix."""
    name = base_name(filename)
    return name[: -len(Path(name).suffix)] if Path(name).suffix else name


def sidecar_key(filename: str | None, ending: str) -> str | None:
    """What a sidecar names: `sam.front.keypoints.json` -> `sam.front`; None without `ending`."""
    name = base_name(filename)
    return name[: -len(ending)] if name.lower().endswith(ending) else None


def _head(upload: UploadFile, size: int) -> bytes:
    upload.file.seek(0)
    head = upload.file.read(size)
    upload.file.seek(0)
    return head


def image_suffix(upload: UploadFile, field: str) -> str:
    """The upload's image type by its signature; 415 when it is not a JPEG or PNG."""
    head = _head(upload, 8)
    suffix = next((suffix for signature, suffix in IMAGE_SIGNATURES.items() if head.startswith(signature)), None)
    if suffix is None:
        raise HTTPException(415, f"{field} ({base_name(upload.filename)}): not a JPEG or PNG image")
    return suffix


def over_pixel_limit(upload: UploadFile, field: str, max_pixels: int) -> str | None:
    """Why the photo cannot be decoded, from its header, or None: a PNG over
    `max_pixels`, or a JPEG over it even at 1/8 scale (its smallest reduced decode)."""
    head = _head(upload, _HEADER_BYTES)
    size = image_size(head)
    if size is None:
        return None  # a header not found here: the decoder reads it, under the same cap
    reduction = 64 if head.startswith(b"\xff\xd8") else 1
    if size[0] * size[1] / reduction > max_pixels:
        return f"{field} ({base_name(upload.filename)}): {size[0]} x {size[1]} pixels, over the limit of {max_pixels}"
    return None


def media_suffix(upload: UploadFile, field: str) -> str:
    """A view's images: ".zip" (frames) or ".mp4" (a video); 415 otherwise."""
    head = _head(upload, 8)
    if head.startswith(ZIP_SIGNATURE):
        return ".zip"
    if head[4:8] in _VIDEO_BOXES:
        return ".mp4"
    raise HTTPException(415, f"{field} ({base_name(upload.filename)}): expected an MP4 video or a zip of frames")


def save(upload: UploadFile, path: Path) -> None:
    upload.file.seek(0)
    with open(path, "wb") as out:
        shutil.copyfileobj(upload.file, out, 1 << 20)


def read_keypoint_json(upload: UploadFile, field: str, max_bytes: int) -> bytes:
    """A keypoint sidecar's bytes, once they are known to be strict JSON of finite,
    bounded numbers (else 413 or 422)."""
    data = _head(upload, max_bytes + 1)
    where = f"{field} ({base_name(upload.filename)})"
    if len(data) > max_bytes:
        raise HTTPException(413, f"{where}: over {max_bytes} bytes")
    try:
        value = loads(data, max_bytes)
    except JsonRefused as e:
        raise HTTPException(422, f"{where}: {e}") from None
    if _largest(value) > MAX_KEYPOINT_VALUE:
        raise HTTPException(422, f"{where}: a number beyond +-{MAX_KEYPOINT_VALUE:g}: not a pixel position or score")
    return data


def _largest(value: Any) -> float:
    """The largest magnitude of the numbers in parsed JSON (a sidecar: small)."""
    if isinstance(value, bool):
        return 0.0
    if isinstance(value, (int, float)):
        return abs(float(value))
    items = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
    return max((_largest(v) for v in items), default=0.0)


def check_npy(upload: UploadFile, field: str, max_pixels: int) -> None:
    """A depth map's header: a 2-D array of at most `max_pixels` real numbers, whose data
    is all there (so loading it allocates only what was sent); 415 or 422 otherwise."""
    where = f"{field} ({base_name(upload.filename)})"
    upload.file.seek(0)
    try:
        version = np.lib.format.read_magic(upload.file)
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, dtype = read_header(upload.file)
        offset = upload.file.tell()
        upload.file.seek(0, 2)
        available = upload.file.tell() - offset
    except ValueError:
        raise HTTPException(415, f"{where}: not a .npy array file") from None
    finally:
        upload.file.seek(0)
    if dtype.kind not in "fiu" or len(shape) != 2:
        raise HTTPException(422, f"{where}: expected a 2-D array of numbers, got {dtype} of shape {shape}")
    if shape[0] * shape[1] > max_pixels or shape[0] * shape[1] * dtype.itemsize > available:
        raise HTTPException(422, f"{where}: the header declares {shape[0]} x {shape[1]}, which its data does not "
                                 f"hold or which is over {max_pixels} pixels")


def stage_photos(folder: Path, photos: list[UploadFile], keypoints: list[UploadFile], depth: list[UploadFile],
                 max_pixels: int, max_sidecar_bytes: int) -> tuple[list[tuple[str, str]], list[str]]:
    """An enrolment's uploads into `folder`, each checked, named by its index
    (photo-003.jpg and photo-003.keypoints.json: no client name reaches the disk, and
    names that differ only in characters a disk would refuse cannot collide). A photo
    over the pixel limit is skipped with its sidecars, as an unreadable one is; 422 when
    none is left. Returns (file stem, client's file name) per photo kept, and why each
    skipped one was."""
    stems: dict[str, tuple[str, str] | None] = {}  # None: skipped
    skipped = []
    for k, upload in enumerate(photos):
        suffix = image_suffix(upload, f"photos[{k}]")
        key = photo_key(upload.filename)
        if key in stems:
            raise HTTPException(422, f"photos[{k}] ({base_name(upload.filename)}): two photos have this name; "
                                     "give each its own, so that its sidecars can be told apart")
        why = over_pixel_limit(upload, f"photos[{k}]", max_pixels)
        if why is not None:
            stems[key] = None
            skipped.append(f"{why}: skipped")
            continue
        stems[key] = (f"photo-{k:03d}", base_name(upload.filename))
        save(upload, folder / f"photo-{k:03d}{suffix}")
    if all(kept is None for kept in stems.values()):
        raise HTTPException(422, "; ".join(skipped) + ": no photo left to enrol from")
    for field, uploads, ending in (("keypoints", keypoints, ".keypoints.json"), ("depth", depth, ".depth.npy")):
        for k, upload in enumerate(uploads):
            where = f"{field}[{k}] ({base_name(upload.filename)})"
            key = sidecar_key(upload.filename, ending)
            if key not in stems:
                raise HTTPException(422, f"{where}: matches no photo; name it after its photo, e.g. "
                                         f"{next(iter(stems), 'NAME')}{ending}")
            if stems[key] is None:
                continue  # its photo was skipped
            target = folder / f"{stems[key][0]}{ending}"
            if target.exists():
                raise HTTPException(422, f"{where}: a second {field} file for the same photo")
            if ending == ".keypoints.json":
                target.write_bytes(read_keypoint_json(upload, f"{field}[{k}]", max_sidecar_bytes))
            else:
                check_npy(upload, f"{field}[{k}]", max_pixels)
                save(upload, target)
    return [kept for kept in stems.values() if kept is not None], skipped


def as_client_names(message: str, names: list[tuple[str, str]], folder: Path) -> str:
    """An enrolment error as the client knows its files (`photo-003.jpg` -> the name it
    uploaded), never with the request folder's path."""
    message = message.replace(f"{folder}/", "").replace(str(folder), "the photos")
    for stem, original in names:
        message = message.replace(stem, photo_key(original))
    return message
