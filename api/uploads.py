"""Checking uploads before anything reads them: size, type by file signature, names."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from fastapi import HTTPException, UploadFile

IMAGE_SIGNATURES = {b"\xff\xd8\xff": ".jpg", b"\x89PNG\r\n\x1a\n": ".png"}
ZIP_SIGNATURE = b"PK\x03\x04"
NPY_SIGNATURE = b"\x93NUMPY"
_VIDEO_BOXES = (b"ftyp",)  # MP4 / MOV: the first box
_SAFE = re.compile(r"[^A-Za-z0-9._-]")


def safe_stem(filename: str | None, fallback: str) -> str:
    """A file name's stem with anything but letters, digits, '.', '_' and '-' removed
    (never a path)."""
    stem = Path(filename or "").name
    for suffix in (".keypoints.json", ".depth.npy"):
        stem = stem.removesuffix(suffix)
    stem = _SAFE.sub("", Path(stem).stem if "." in stem else stem).strip(".")
    return stem or fallback


def image_suffix(head: bytes) -> str | None:
    return next((suffix for signature, suffix in IMAGE_SIGNATURES.items() if head.startswith(signature)), None)


async def read_image(upload: UploadFile, field: str) -> tuple[bytes, str]:
    data = await upload.read()
    suffix = image_suffix(data[:8])
    if suffix is None:
        raise HTTPException(415, f"{field} ({upload.filename}): not a JPEG or PNG image")
    return data, suffix


async def read_json(upload: UploadFile, field: str) -> Any:
    data = await upload.read()
    try:
        return json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise HTTPException(422, f"{field} ({upload.filename}): not valid JSON ({e})") from None


async def read_npy(upload: UploadFile, field: str) -> bytes:
    data = await upload.read()
    if not data.startswith(NPY_SIGNATURE):
        raise HTTPException(415, f"{field} ({upload.filename}): not a .npy array file")
    return data


async def read_media(upload: UploadFile, field: str) -> tuple[bytes, str]:
    """A view's images: a video (MP4/MOV) or a zip of frames."""
    data = await upload.read()
    if data.startswith(ZIP_SIGNATURE):
        return data, ".zip"
    if data[4:8] in _VIDEO_BOXES:
        return data, ".mp4"
    raise HTTPException(415, f"{field} ({upload.filename}): expected an MP4 video or a zip of frames")
