"""Losses of the heatmap networks (apart from the training loop)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from vision.config import HeatmapNetConfig
from vision.heatmaps import gaussian_targets, to_cells


def heatmap_loss(heatmaps: torch.Tensor, keypoints: torch.Tensor, valid: torch.Tensor, config: HeatmapNetConfig
                 ) -> torch.Tensor:
    """Squared error to Gaussian targets, summed over each map, averaged over keypoints:
    heatmaps (B, K, h, w); keypoints (B, K, 2) in input pixels; valid (B, K). A keypoint
    out of view has an all-zero target, which teaches the network a low confidence."""
    target = gaussian_targets(to_cells(keypoints), valid, heatmaps.shape[-2:], config.sigma)
    return ((heatmaps - target) ** 2).sum(dim=(-1, -2)).mean()


def depth_loss(depth: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """L1 (m) over the body's pixels, between depths relative to their median: the
    prediction's median over the mask is removed first, so only the shape is learned."""
    m = mask.float()
    pred = depth - _masked_median(depth, mask)
    return ((pred - target).abs() * m).sum() / m.sum().clamp(min=1)


def mask_loss(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return F.binary_cross_entropy_with_logits(logits, mask.float())


def _masked_median(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, 1, h, w) -> (B, 1, 1, 1): the median of each map over its mask (0 if empty)."""
    values = torch.where(mask, x, torch.nan).flatten(1)
    median = values.nanmedian(dim=1).values
    return torch.nan_to_num(median, nan=0.0).view(-1, 1, 1, 1)
