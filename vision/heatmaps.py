"""Heatmap targets and their decoding, in output-cell coordinates.

Cell (i, j) of a map at stride s of the input covers input pixels around
x = (j + 0.5) s - 0.5, y = (i + 0.5) s - 0.5 (pixel centres at integers).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

STRIDE = 2  # input pixels per output cell
_WINDOW = 2  # decoding refines within (2 * _WINDOW + 1)^2 cells of the peak


def to_cells(xy: torch.Tensor) -> torch.Tensor:
    """Input pixels (..., 2) -> output-cell coordinates."""
    return (xy + 0.5) / STRIDE - 0.5


def to_pixels(cells: torch.Tensor) -> torch.Tensor:
    return (cells + 0.5) * STRIDE - 0.5


def gaussian_targets(cells: torch.Tensor, valid: torch.Tensor, size: tuple[int, int], sigma: float) -> torch.Tensor:
    """cells (B, K, 2) keypoints in output cells, valid (B, K) -> (B, K, h, w) Gaussians
    of peak 1 (all zero for an invalid keypoint)."""
    h, w = size
    ys = torch.arange(h, dtype=cells.dtype, device=cells.device)
    xs = torch.arange(w, dtype=cells.dtype, device=cells.device)
    gx = torch.exp(-((xs - cells[..., :1]) ** 2) / (2 * sigma**2))  # (B, K, w)
    gy = torch.exp(-((ys - cells[..., 1:]) ** 2) / (2 * sigma**2))  # (B, K, h)
    return gy[..., :, None] * gx[..., None, :] * valid[..., None, None].to(cells.dtype)


def decode(heatmaps: torch.Tensor) -> torch.Tensor:
    """(B, K, h, w) -> (B, K, 3): [x, y] in output cells (sub-cell: the positive mass's
    centroid in a window around the peak) and the confidence (the peak value in [0, 1])."""
    b, k, h, w = heatmaps.shape
    flat = heatmaps.flatten(2)
    peak, index = flat.max(dim=-1)
    iy, ix = index // w, index % w
    padded = F.pad(heatmaps, (_WINDOW,) * 4)
    offsets = torch.arange(-_WINDOW, _WINDOW + 1, device=heatmaps.device)
    rows = (iy[..., None] + offsets + _WINDOW)[..., :, None]  # (B, K, n, 1)
    cols = (ix[..., None] + offsets + _WINDOW)[..., None, :]  # (B, K, 1, n)
    bi = torch.arange(b, device=heatmaps.device)[:, None, None, None]
    ki = torch.arange(k, device=heatmaps.device)[None, :, None, None]
    patch = padded[bi, ki, rows, cols].clamp(min=0)  # (B, K, n, n)
    mass = patch.sum(dim=(-1, -2)).clamp(min=1e-6)
    dy = (patch.sum(dim=-1) * offsets).sum(-1) / mass
    dx = (patch.sum(dim=-2) * offsets).sum(-1) / mass
    xy = torch.stack([ix + dx, iy + dy], dim=-1).to(heatmaps.dtype)
    return torch.cat([xy, peak.clamp(0, 1)[..., None]], dim=-1)
