"""The camera models by name, and building one from its dict form."""

from __future__ import annotations

from typing import Any

from body.cameras._fields import FieldReader
from body.cameras.base import CameraModel
from body.cameras.equidistant import EquidistantCamera
from body.cameras.ocam import OCamCamera
from body.cameras.pinhole import PinholeCamera

CAMERA_MODELS: dict[str, type[CameraModel]] = {
    cls.model: cls for cls in (OCamCamera, EquidistantCamera, PinholeCamera)
}


def camera_from_dict(data: Any, prefix: str = "") -> CameraModel:
    """Build a camera from `to_dict()` output, dispatching on data["model"].

    Errors are ValueError("{prefix}{key}: ..."), e.g. with prefix "rig.json: left.":
    "rig.json: left.model: unknown camera model 'foo' (expected one of ocam, ...)".
    """
    r = FieldReader(data, prefix)
    model = r.raw("model")
    if model not in CAMERA_MODELS:
        raise r.error("model", f"unknown camera model {model!r} (expected one of {', '.join(CAMERA_MODELS)})")
    return CAMERA_MODELS[model].from_dict(data, prefix)
