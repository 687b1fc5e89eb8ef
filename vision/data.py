"""Training batches from the rendered frame sets (`synth.frames`).

Both sets give batches of: images (B, 3, H, W) float in [0, 1] (BGR), keypoints (B, 56, 2)
in input pixels, valid (B, 56) (in view and inside the input) and occluded (B, 56).
Photo batches also give depth (B, 1, h, w) (metres relative to the body's median depth)
and mask (B, 1, h, w), at the output resolution.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from body import skeleton
from body.cameras import load_rig
from synth.frames import load_frames
from vision import crops
from vision.config import HeatmapNetConfig


class EgoViews:
    """Each view of each stereo frame, as one item (index = 2 * frame + view)."""

    def __init__(self, root: str, config: HeatmapNetConfig) -> None:
        meta, shards = load_frames(root)
        if meta["kind"] != "ego":
            raise ValueError(f"{root}: a {meta['kind']} frame set, not ego")
        size = meta["frame_set"]["size"]
        if (size, size) != tuple(config.input_size):
            raise ValueError(f"{root}: images of {size} px; the network takes {config.input_size}")
        rig = load_rig(Path(root) / "rig.json")
        factor = size / rig.cameras[0].width
        self.pixel_factor = 1 / factor  # rig pixels per input pixel
        self.images = np.concatenate([s["images"] for s in shards]).reshape(-1, size, size, 3)
        self.uv = np.concatenate([s["uv"] for s in shards]).reshape(-1, skeleton.NUM_KEYPOINTS, 2)  # rig pixels
        self.keypoints = self.uv * factor + 0.5 * factor - 0.5  # input pixels
        self.in_view = np.concatenate([s["in_view"] for s in shards]).reshape(len(self.uv), -1)
        inside = ((self.keypoints >= -0.5) & (self.keypoints <= size - 0.5)).all(-1)
        self.valid = self.in_view & inside
        self.occluded = np.concatenate([s["occluded"] for s in shards]).reshape(len(self.uv), -1)

    def __len__(self) -> int:
        return len(self.images)

    def batch(self, index: np.ndarray, rng: np.random.Generator | None = None) -> dict[str, torch.Tensor]:
        return {
            "images": torch.from_numpy(self.images[index]).permute(0, 3, 1, 2).float() / 255,
            "keypoints": torch.from_numpy(self.keypoints[index]).float(),
            "valid": torch.from_numpy(self.valid[index]),
            "occluded": torch.from_numpy(self.occluded[index]),
        }


class PhotoCrops:
    """Person crops of the photos. With an `rng` (training) each crop is drawn: a box
    around the person of random margin, offset and tilt, mirrored half the time, or (a
    quarter of the time) the whole photo, as the first pass of inference sees it.
    Without, the box of margin 1.25 around the true keypoints."""

    WHOLE_IMAGE = 0.25

    def __init__(self, root: str, config: HeatmapNetConfig) -> None:
        meta, shards = load_frames(root)
        if meta["kind"] != "photo":
            raise ValueError(f"{root}: a {meta['kind']} frame set, not photo")
        self.config = config
        self.fields = {key: np.concatenate([s[key] for s in shards]) for key in shards[0]}

    def __len__(self) -> int:
        return len(self.fields["images"])

    def transform(self, n: int, rng: np.random.Generator | None) -> tuple[np.ndarray, bool]:
        """The crop of photo n: A (2, 3) image -> input pixels, and whether it is mirrored."""
        h, w = self.config.input_size
        image = self.fields["images"][n]
        if rng is not None and rng.random() < self.WHOLE_IMAGE:
            A = crops.whole_image(image.shape[1], image.shape[0], (h, w))
        else:
            margin = 1.25 if rng is None else rng.uniform(1.1, 1.6)
            centre, size = crops.person_box(self.fields["uv"][n], self.fields["in_view"][n], h / w, margin)
            rotation = 0.0
            if rng is not None:
                centre = centre + rng.uniform(-0.08, 0.08, 2) * size
                rotation = float(np.clip(rng.normal(0, 8), -20, 20))
            A = crops.crop_transform(centre, size, (h, w), rotation)
        flip = rng is not None and rng.random() < 0.5
        if flip:
            A = np.array([[-1.0, 0.0, w - 1.0], [0.0, 1.0, 0.0]]) @ np.vstack([A, [0, 0, 1]])
        return A, flip

    def batch(self, index: np.ndarray, rng: np.random.Generator | None = None) -> dict[str, torch.Tensor]:
        out_size = self.config.output_size
        items = {key: [] for key in ("images", "keypoints", "valid", "occluded", "depth", "mask")}
        for n in index:
            A, flip = self.transform(int(n), rng)
            order = np.array(skeleton.MIRROR) if flip else np.arange(skeleton.NUM_KEYPOINTS)
            xy = crops.apply(A, self.fields["uv"][n].astype(np.float64))[order]
            h, w = self.config.input_size
            inside = (xy >= -0.5).all(-1) & (xy[:, 0] <= w - 0.5) & (xy[:, 1] <= h - 0.5)
            A_out = crops.scaled(A, 0.5)
            mask = crops.warp(self.fields["mask"][n].astype(np.uint8), A_out, out_size, nearest=True) > 0
            depth = crops.warp(self.fields["depth"][n].astype(np.float32), A_out, out_size, nearest=True)
            depth = depth - (np.median(depth[mask]) if mask.any() else 0.0)
            items["images"].append(crops.warp(np.ascontiguousarray(self.fields["images"][n]), A, (h, w)))
            items["keypoints"].append(xy)
            items["valid"].append(self.fields["in_view"][n][order] & inside)
            items["occluded"].append(self.fields["occluded"][n][order])
            items["depth"].append(np.where(mask, depth, 0.0))
            items["mask"].append(mask)
        out = {key: torch.from_numpy(np.stack(value)) for key, value in items.items()}
        out["images"] = out["images"].permute(0, 3, 1, 2).float() / 255
        out["keypoints"] = out["keypoints"].float()
        out["depth"], out["mask"] = out["depth"].float()[:, None], out["mask"][:, None]
        return out


def frame_set(kind: str, root: str, config: HeatmapNetConfig) -> EgoViews | PhotoCrops:
    return EgoViews(root, config) if kind == "ego" else PhotoCrops(root, config)
