"""A 2D-to-3D lifter: the 16 body keypoints' 3D shape from their 2D positions in one
photo, learnt from real motion capture (`python -m enroll.lifter_train`), as the fit's
3D cue (`Photo.landmarks3d`).

A monocular fit leaves each limb's depth free; the lifter reads it from the whole 2D
configuration, as "simple baseline" lifters do (Martinez et al. 2017): a residual MLP
over the keypoints' normalised rays.

Normalisation (the same in training and use): the rays of the detected keypoints are
turned so that their centre lies on the optical axis of a virtual camera (so a person
off the photo's centre looks as if seen head on), centred, and divided by their RMS
spread. The output is the shape in that virtual camera's axes, centred, in units of the
person's depth times that spread; `lift` turns it back onto the photo camera's axes. The
fit matches the cue's centre and size to the body's, so only the shape matters.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from torch import nn

from body import skeleton
from body.geometry import ray_rotation

LIFTER_FILE = Path(__file__).resolve().parent / "priors" / "lifter.pt"
BODY = list(skeleton.BODY)  # the 16 body keypoints, lifted together
NOMINAL_SPREAD_M = 0.45  # RMS distance of an adult's body keypoints from their centre: gives metres
MIN_LIFTED = 8  # body keypoints the lifter needs to see


@dataclass(frozen=True)
class LifterConfig:
    width: int = 512
    blocks: int = 2  # residual blocks of two layers each
    dropout: float = 0.1

    @classmethod
    def from_dict(cls, data: dict) -> LifterConfig:
        return cls(**data)


def normalise(rays: torch.Tensor, present: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """rays (B, 16, 2): image coordinates over the focal length, (u - cx) / f; present
    (B, 16) bool. -> inputs (B, 16, 2) (0 where absent), the rotation R (B, 3, 3) from the
    virtual camera to the photo camera's axes, and the spread (B,)."""
    w = present.to(rays.dtype)[..., None]
    count = w.sum(1).clamp(min=1)
    centre = (rays * w).sum(1) / count
    rotation = ray_rotation(torch.cat([centre, torch.ones_like(centre[:, :1])], -1))
    virtual = torch.cat([rays, torch.ones_like(rays[..., :1])], -1) @ rotation  # rows: R^T d
    xy = virtual[..., :2] / virtual[..., 2:]
    xy = xy - (xy * w).sum(1, keepdim=True) / count[:, None]
    spread = ((xy.square().sum(-1, keepdim=True) * w).sum(1) / count).sqrt().clamp(min=1e-6)[:, 0]
    return xy / spread[:, None, None] * w, rotation, spread


class Lifter(nn.Module):
    """(B, 16, 2) normalised 2D keypoints and (B, 16) presence -> (B, 16, 3) the centred
    3D shape in the virtual camera's axes (units as in the module's docstring)."""

    def __init__(self, config: LifterConfig = LifterConfig()) -> None:
        super().__init__()
        self.config = config
        k, w = len(BODY), config.width
        self.inp = nn.Linear(3 * k, w)
        self.blocks = nn.ModuleList(
            nn.Sequential(nn.LayerNorm(w), nn.ReLU(), nn.Dropout(config.dropout), nn.Linear(w, w),
                          nn.LayerNorm(w), nn.ReLU(), nn.Dropout(config.dropout), nn.Linear(w, w))
            for _ in range(config.blocks))
        self.out = nn.Linear(w, 3 * k)

    def forward(self, inputs: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
        h = self.inp(torch.cat([inputs, present[..., None].to(inputs.dtype)], -1).flatten(1))
        for block in self.blocks:
            h = h + block(h)
        shape = self.out(h).unflatten(1, (len(BODY), 3))
        return shape - shape.mean(1, keepdim=True)

    def save(self, path: str | Path, meta: dict) -> None:
        torch.save({"config": asdict(self.config), "state": self.state_dict(), "meta": meta}, path)

    @classmethod
    def load(cls, path: str | Path) -> Lifter:
        data = torch.load(path, map_location="cpu", weights_only=True)
        lifter = cls(LifterConfig.from_dict(data["config"]))
        lifter.load_state_dict(data["state"])
        return lifter.eval()


def to_camera(shape: torch.Tensor, rotation: torch.Tensor, spread: torch.Tensor) -> torch.Tensor:
    """The lifter's output (B, 16, 3) -> the shape in the photo camera's axes, scaled to
    `NOMINAL_SPREAD_M` (the fit matches its size anyway)."""
    camera = (shape * spread[:, None, None]) @ rotation.transpose(-1, -2)
    rms = camera.square().sum(-1).mean(1).sqrt().clamp(min=1e-9)
    return camera * (NOMINAL_SPREAD_M / rms)[:, None, None]


@lru_cache(maxsize=1)
def shipped() -> Lifter | None:
    return Lifter.load(LIFTER_FILE) if LIFTER_FILE.is_file() else None


def lift(keypoints: np.ndarray, focal_px: float, width: int, height: int, lifter: Lifter | None = None) -> np.ndarray | None:
    """(56, 3) u, v, score in a photo of `width` x `height` -> (56, 3) the body
    keypoints' 3D cue in the photo camera's axes (metres, up to the centre and size the
    fit matches), NaN elsewhere; None without a lifter or with too few body keypoints."""
    lifter = lifter or shipped()
    body = keypoints[BODY]
    present = body[:, 2] > 0
    if lifter is None or present.sum() < MIN_LIFTED:
        return None
    rays = (body[:, :2] - np.array([width / 2, height / 2])) / focal_px
    with torch.no_grad():
        inputs, rotation, spread = normalise(torch.as_tensor(rays, dtype=torch.float32)[None],
                                             torch.as_tensor(present)[None])
        shape = to_camera(lifter(inputs, torch.as_tensor(present)[None]), rotation, spread)[0]
    out = np.full((skeleton.NUM_KEYPOINTS, 3), np.nan)
    out[BODY] = shape.numpy()
    return out
