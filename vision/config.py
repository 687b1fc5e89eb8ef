"""Frozen configs of the heatmap networks and their training; saved in every checkpoint."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


def _from_dict(cls, data: dict[str, Any]):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown fields {sorted(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


@dataclass(frozen=True)
class HeatmapNetConfig:
    """An EfficientNet-style encoder (a strided stem, then MBConv stages of `widths` with
    `depths` blocks, Hard-Swish) and a CNN decoder (3 stacks of 2 conv + BN + ReLU, each
    up-sampled and joined with the encoder's features of its resolution), seeing the
    image and, with `coordinates`, where each pixel lies in it. Outputs are at
    half the input resolution: one heatmap per keypoint, and with `dense` a relative
    depth map and a person-mask logit."""

    input_size: tuple[int, int] = (128, 128)  # (H, W) the network sees
    keypoints: int = 56
    widths: tuple[int, ...] = (16, 24, 40)
    depths: tuple[int, ...] = (1, 2, 2)
    expansion: int = 4  # MBConv expansion of the strided stages
    decoder_widths: tuple[int, int, int] = (64, 32, 16)
    dense: bool = False
    sigma: float = 1.5  # std of the heatmap targets, in output cells
    # pixel coordinates as two more input channels: a head-mounted camera sees the left
    # leg on the left, and a convolution alone cannot know where in the image it is
    coordinates: bool = True

    @property
    def output_size(self) -> tuple[int, int]:
        return self.input_size[0] // 2, self.input_size[1] // 2

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HeatmapNetConfig:
        return _from_dict(cls, data)


EGO_NET = HeatmapNetConfig()
PHOTO_NET = HeatmapNetConfig(input_size=(192, 144), dense=True)


@dataclass(frozen=True)
class HeatmapTrainConfig:
    kind: str  # "ego" | "photo": which frame sets (`synth.frames`) it reads
    data: str  # training frame set
    val_data: str | None = None
    steps: int = 6000
    batch_size: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 200
    seed: int = 0
    threads: int = 2
    checkpoint_every: int = 250
    val_every: int = 500
    depth_weight: float = 1.0  # photo: L1 on relative depth (m) over the body
    mask_weight: float = 0.1  # photo: BCE of the person mask
    init: str | None = None  # a checkpoint whose weights the run starts from (a fine-tune)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HeatmapTrainConfig:
        return _from_dict(cls, data)
