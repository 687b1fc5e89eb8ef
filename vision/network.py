"""The heatmap network (see `HeatmapNetConfig`).

Input: (B, 3, H, W) float images in [0, 1], BGR as OpenCV reads them. Output: a dict
with "heatmaps" (B, K, H/2, W/2) and, for a dense model, "depth" and "mask"
(B, 1, H/2, W/2; the mask as a logit).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vision.config import HeatmapNetConfig


def _conv_bn(c_in: int, c_out: int, kernel: int = 3, stride: int = 1, groups: int = 1) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, kernel, stride, kernel // 2, groups=groups, bias=False), nn.BatchNorm2d(c_out)]


class SqueezeExcite(nn.Module):
    def __init__(self, channels: int, squeezed: int) -> None:
        super().__init__()
        self.reduce = nn.Conv2d(channels, squeezed, 1)
        self.expand = nn.Conv2d(squeezed, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = F.adaptive_avg_pool2d(x, 1)
        return x * F.hardsigmoid(self.expand(F.hardswish(self.reduce(s))))


class MBConv(nn.Module):
    """Mobile inverted bottleneck: 1x1 expansion, depthwise 3x3, squeeze-excite, 1x1
    projection; a residual when the shape is kept."""

    def __init__(self, c_in: int, c_out: int, stride: int, expansion: int) -> None:
        super().__init__()
        hidden = c_in * expansion
        layers: list[nn.Module] = []
        if expansion != 1:
            layers += [*_conv_bn(c_in, hidden, 1), nn.Hardswish()]
        layers += [*_conv_bn(hidden, hidden, 3, stride, groups=hidden), nn.Hardswish(),
                   SqueezeExcite(hidden, max(4, c_in // 4)), *_conv_bn(hidden, c_out, 1)]
        self.block = nn.Sequential(*layers)
        self.residual = stride == 1 and c_in == c_out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.block(x)
        return x + y if self.residual else y


class HeatmapNet(nn.Module):
    def __init__(self, config: HeatmapNetConfig) -> None:
        super().__init__()
        self.config = config
        w = config.widths
        self.stem = nn.Sequential(*_conv_bn(5 if config.coordinates else 3, w[0], 3, 2), nn.Hardswish())
        stages, c = [], w[0]
        for i, (width, depth) in enumerate(zip(w, config.depths)):
            # the first stage keeps the stem's resolution and expands by 1, as in EfficientNet
            blocks = [MBConv(c if b == 0 else width, width, 2 if (b == 0 and i > 0) else 1,
                             1 if i == 0 else config.expansion) for b in range(depth)]
            stages.append(nn.Sequential(*blocks))
            c = width
        self.stages = nn.ModuleList(stages)
        d = config.decoder_widths
        skips = (0, w[1], w[0])  # the deepest stack has no skip; then 1/4 and 1/2 resolution
        ins = (w[-1], d[0], d[1])
        self.decoder = nn.ModuleList(
            nn.Sequential(*_conv_bn(ins[i] + skips[i], d[i]), nn.ReLU(inplace=True), *_conv_bn(d[i], d[i]),
                          nn.ReLU(inplace=True))
            for i in range(3)
        )
        self.head = nn.Conv2d(d[2], config.keypoints + (2 if config.dense else 0), 1)

    def forward(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        x = images - 0.5
        if self.config.coordinates:
            b, _, h, w = images.shape
            ys = torch.linspace(-1, 1, h, dtype=x.dtype, device=x.device).view(1, 1, h, 1).expand(b, 1, h, w)
            xs = torch.linspace(-1, 1, w, dtype=x.dtype, device=x.device).view(1, 1, 1, w).expand(b, 1, h, w)
            x = torch.cat([x, xs, ys], dim=1)
        x = self.stem(x)
        features = []
        for stage in self.stages:
            x = stage(x)
            features.append(x)  # 1/2, 1/4, 1/8 of the input
        x = self.decoder[0](features[2])
        for i, skip in ((1, features[1]), (2, features[0])):
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = self.decoder[i](torch.cat([x, skip], dim=1))
        out = self.head(x)
        k = self.config.keypoints
        result = {"heatmaps": out[:, :k]}
        if self.config.dense:
            result["depth"], result["mask"] = out[:, k : k + 1], out[:, k + 1 : k + 2]
        return result
