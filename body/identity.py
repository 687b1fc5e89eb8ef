"""The identity prior that enrolment writes and the tracker reads.

A person's standing height, body-model shape, bone lengths (one per `skeleton.BONES`
segment) and N exemplar poses (N x 56 x 3) in canonical form: root-centred (the hip
midpoint at the origin), heading-normalised (rotated about the vertical so the body
faces -Y, its left towards +X), metres, Z up.

JSON layout (versioned by "format"):
    {"format": "rewind.identity/1", "height_m": 1.75,
     "body_model": {"name": "anny", "shape_names": [...], "shape": [...]},
     "bone_lengths": {"names": [...], "values_m": [...]},
     "exemplars": {"names": [56 names], "poses": [N x 56 x 3]},
     "meta": {...free-form provenance...}}
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from body import skeleton
from body.geometry import heading_rotation

IDENTITY_FORMAT = "rewind.identity/1"
HEIGHT_RANGE_M = (0.5, 2.5)  # standing heights a profile may have (enrolment checks its input against it)
NUM_EXEMPLARS = 10  # exemplar poses a full profile keeps
MAX_BONE_M = 1.0
# Canonical-form tolerances when reading a file: 1 mm, and a heading within 1 degree.
_CENTRE_TOL_M = 1e-3
_HEADING_TOL = math.sin(math.radians(1.0))


class IdentityError(ValueError):
    """An identity prior that breaks the schema; the message names the field."""


def canonicalize(keypoints):
    """(..., 56, 3) world keypoints -> canonical form (same type: numpy or torch).

    The left direction is the mean of the hip and shoulder left-right axes, which is
    steadier than either alone.
    """
    import torch

    is_numpy = isinstance(keypoints, np.ndarray)
    kp = torch.as_tensor(keypoints)
    i = skeleton.INDEX
    root = 0.5 * (kp[..., i["left_hip"], :] + kp[..., i["right_hip"], :])
    left = (kp[..., i["left_hip"], :] - kp[..., i["right_hip"], :]) + (
        kp[..., i["left_shoulder"], :] - kp[..., i["right_shoulder"], :]
    )
    # forward = left x up, rotated onto -Y
    forward = torch.stack([left[..., 1], -left[..., 0], torch.zeros_like(left[..., 0])], dim=-1)
    rotation = heading_rotation(forward)
    out = (kp - root[..., None, :]) @ rotation.transpose(-1, -2)
    return out.numpy() if is_numpy else out


@dataclass(frozen=True)
class IdentityPrior:
    height_m: float
    body_model: str
    shape_names: tuple[str, ...]
    shape: tuple[float, ...]
    bone_lengths: np.ndarray  # (len(skeleton.BONES),) metres
    exemplars: np.ndarray  # (N, 56, 3) canonical form, metres
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone_lengths", np.asarray(self.bone_lengths, dtype=np.float64))
        object.__setattr__(self, "exemplars", np.asarray(self.exemplars, dtype=np.float64))
        _validate(self)

    @property
    def num_exemplars(self) -> int:
        return self.exemplars.shape[0]

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": IDENTITY_FORMAT,
            "height_m": float(self.height_m),
            "body_model": {"name": self.body_model, "shape_names": list(self.shape_names), "shape": list(self.shape)},
            "bone_lengths": {"names": list(skeleton.BONE_NAMES), "values_m": self.bone_lengths.round(6).tolist()},
            "exemplars": {"names": list(skeleton.KEYPOINT_NAMES), "poses": self.exemplars.round(6).tolist()},
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, data: Any) -> IdentityPrior:
        """Validate and build; errors name the field as `identity.<path>`."""
        where = "identity"
        if not isinstance(data, dict):
            raise IdentityError(f"{where}: expected a JSON object, got {type(data).__name__}")
        fmt = data.get("format")
        if fmt != IDENTITY_FORMAT:
            raise IdentityError(f"{where}.format: expected {IDENTITY_FORMAT!r}, got {fmt!r}")
        model = _get(data, "body_model", dict, where)
        bones = _get(data, "bone_lengths", dict, where)
        exemplars = _get(data, "exemplars", dict, where)
        _expect_names(_get(bones, "names", list, f"{where}.bone_lengths"), skeleton.BONE_NAMES, f"{where}.bone_lengths.names")
        _expect_names(
            _get(exemplars, "names", list, f"{where}.exemplars"), skeleton.KEYPOINT_NAMES, f"{where}.exemplars.names"
        )
        return cls(
            height_m=_number(data.get("height_m"), f"{where}.height_m"),
            body_model=_get(model, "name", str, f"{where}.body_model"),
            shape_names=tuple(_get(model, "shape_names", list, f"{where}.body_model")),
            shape=tuple(_numbers(_get(model, "shape", list, f"{where}.body_model"), f"{where}.body_model.shape")),
            bone_lengths=_array(_get(bones, "values_m", list, f"{where}.bone_lengths"), f"{where}.bone_lengths.values_m"),
            exemplars=_array(_get(exemplars, "poses", list, f"{where}.exemplars"), f"{where}.exemplars.poses"),
            meta=data.get("meta", {}) or {},
        )

    def save(self, path: str | Path) -> None:
        """Write atomically: a reader sees the old file or the new one, never half."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=1))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> IdentityPrior:
        try:
            data = json.loads(Path(path).read_text())
        except json.JSONDecodeError as e:
            raise IdentityError(f"{path}: not valid JSON ({e})") from None
        try:
            return cls.from_dict(data)
        except IdentityError as e:
            raise IdentityError(f"{path}: {e}") from None


def _validate(prior: IdentityPrior) -> None:
    lo, hi = HEIGHT_RANGE_M
    if not (isinstance(prior.height_m, (int, float)) and math.isfinite(prior.height_m) and lo <= prior.height_m <= hi):
        raise IdentityError(f"identity.height_m: expected metres in [{lo}, {hi}], got {prior.height_m!r}")
    if len(prior.shape) != len(prior.shape_names):
        raise IdentityError(
            f"identity.body_model.shape: {len(prior.shape)} values for {len(prior.shape_names)} shape_names"
        )
    if not all(math.isfinite(v) for v in prior.shape):
        raise IdentityError("identity.body_model.shape: values must be finite numbers")
    b = prior.bone_lengths
    if b.shape != (len(skeleton.BONES),):
        raise IdentityError(f"identity.bone_lengths.values_m: expected {len(skeleton.BONES)} lengths, got shape {b.shape}")
    bad = np.flatnonzero(~(np.isfinite(b) & (b > 0) & (b < MAX_BONE_M)))
    if bad.size:
        raise IdentityError(
            f"identity.bone_lengths.values_m[{bad[0]}] ({skeleton.BONE_NAMES[bad[0]]}): "
            f"expected a length in (0, {MAX_BONE_M}) m, got {b[bad[0]]!r}"
        )
    e = prior.exemplars
    if e.ndim != 3 or e.shape[1:] != (skeleton.NUM_KEYPOINTS, 3) or e.shape[0] < 1:
        raise IdentityError(f"identity.exemplars.poses: expected N x {skeleton.NUM_KEYPOINTS} x 3 with N >= 1, got {e.shape}")
    if not np.isfinite(e).all():
        n = int(np.argwhere(~np.isfinite(e))[0, 0])
        raise IdentityError(f"identity.exemplars.poses[{n}]: not all values are finite")
    i = skeleton.INDEX
    root = 0.5 * (e[:, i["left_hip"]] + e[:, i["right_hip"]])
    left = e[:, i["left_hip"]] - e[:, i["right_hip"]] + e[:, i["left_shoulder"]] - e[:, i["right_shoulder"]]
    off_centre = np.linalg.norm(root, axis=-1) > _CENTRE_TOL_M
    off_heading = (np.abs(left[:, 1]) > _HEADING_TOL * np.linalg.norm(left[:, :2], axis=-1)) | (left[:, 0] <= 0)
    bad = np.flatnonzero(off_centre | off_heading)
    if bad.size:
        raise IdentityError(
            f"identity.exemplars.poses[{bad[0]}]: not in canonical form (root-centred, facing -Y); "
            "pass world poses through body.identity.canonicalize first"
        )


def _get(obj: dict, key: str, kind: type, where: str):
    if key not in obj:
        raise IdentityError(f"{where}.{key}: missing")
    value = obj[key]
    if not isinstance(value, kind):
        raise IdentityError(f"{where}.{key}: expected {kind.__name__}, got {type(value).__name__}")
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise IdentityError(f"{where}: expected a number, got {value!r}")
    return float(value)


def _numbers(values: list, where: str) -> list[float]:
    return [_number(v, f"{where}[{k}]") for k, v in enumerate(values)]


def _array(values: list, where: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64)
    except (ValueError, TypeError):
        raise IdentityError(f"{where}: expected a rectangular array of numbers") from None


def _expect_names(names: list, expected: tuple[str, ...], where: str) -> None:
    if tuple(names) != expected:
        missing = [n for n in expected if n not in names]
        extra = [n for n in names if n not in expected]
        detail = f"missing {missing[:3]}" if missing else f"unknown {extra[:3]}" if extra else "wrong order"
        raise IdentityError(f"{where}: expected the {len(expected)} names of the toolkit's layout ({detail})")
