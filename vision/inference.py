"""Running a heatmap network: batch-norm folded into the convolutions, channels-last
memory, and keypoints mapped back from the network's input to the image's pixels."""

from __future__ import annotations

import copy

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from vision import crops
from vision.heatmaps import decode, to_pixels
from vision.network import HeatmapNet


def fold_batchnorm(model: HeatmapNet) -> HeatmapNet:
    """A copy of the (eval-mode) network with every Conv2d + BatchNorm2d pair fused into
    one convolution: the same function, fewer passes over memory."""
    model = copy.deepcopy(model).eval()
    for module in model.modules():
        if isinstance(module, nn.Sequential):
            for i in range(len(module) - 1):
                if isinstance(module[i], nn.Conv2d) and isinstance(module[i + 1], nn.BatchNorm2d):
                    module[i] = fuse_conv_bn_eval(module[i], module[i + 1])
                    module[i + 1] = nn.Identity()
    return model


class Detector:
    """Images -> keypoints [x, y, confidence] (and for a dense network, depth and mask)."""

    def __init__(self, model: HeatmapNet) -> None:
        self.config = model.config
        self.model = fold_batchnorm(model).to(memory_format=torch.channels_last)

    @torch.inference_mode()
    def forward(self, inputs: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, 3, H, W) floats in [0, 1] at the input size -> the network's outputs."""
        return self.model(inputs.contiguous(memory_format=torch.channels_last))

    def run(self, inputs: torch.Tensor) -> dict[str, torch.Tensor]:
        """The outputs plus "keypoints" (B, K, 3) in input pixels."""
        out = self.forward(inputs)
        kp = decode(out["heatmaps"])
        return {**out, "keypoints": torch.cat([to_pixels(kp[..., :2]), kp[..., 2:]], dim=-1)}

    def prepare(self, images: np.ndarray) -> torch.Tensor:
        """(B, H, W, 3) uint8 BGR -> (B, 3, h, w) network inputs (area-averaged resize)."""
        h, w = self.config.input_size
        if images.shape[1:3] != (h, w):
            images = np.stack([cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA) for im in images])
        return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float().div_(255)

    def keypoints(self, heatmaps: torch.Tensor, image_size: tuple[int, int]) -> np.ndarray:
        """(B, K, h, w) heatmaps of whole (H, W) = `image_size` images -> (B, K, 3)
        keypoints in the images' pixels."""
        kp = decode(heatmaps).numpy().astype(np.float64)
        kp[..., :2] = to_pixels(torch.from_numpy(kp[..., :2])).numpy()
        for axis, (image, net) in enumerate(zip(image_size[::-1], self.config.input_size[::-1])):
            kp[..., axis] = (kp[..., axis] + 0.5) * image / net - 0.5
        return kp

    def detect(self, images: np.ndarray) -> np.ndarray:
        """Whole images (B, H, W, 3) uint8 BGR -> (B, K, 3) keypoints in their pixels."""
        return self.keypoints(self.forward(self.prepare(images))["heatmaps"], images.shape[1:3])

    def detect_crop(self, image: np.ndarray, A: np.ndarray) -> dict[str, np.ndarray]:
        """One image (H, W, 3) uint8 BGR seen through the crop A (2, 3) -> "keypoints"
        (K, 3) in the image's pixels, and for a dense network "depth" and "mask" (mask
        probability) at the output resolution with "A_out", their crop map."""
        size = self.config.input_size
        inputs = torch.from_numpy(crops.warp(image, A, size)).permute(2, 0, 1)[None].float().div_(255)
        out = self.run(inputs)
        kp = out["keypoints"][0].numpy().astype(np.float64)
        kp[:, :2] = crops.apply(crops.invert(A), kp[:, :2])
        result = {"keypoints": kp}
        if self.config.dense:
            result["depth"] = out["depth"][0, 0].numpy()
            result["mask"] = torch.sigmoid(out["mask"][0, 0]).numpy()
            result["A_out"] = crops.scaled(A, 0.5)
        return result
