"""Heatmap targets and their decoding, in output-cell coordinates.

Cell (i, j) of a map at stride s of the input covers input pixels around
x = (j + 0.5) s - 0.5, y = (i + 0.5) s - 0.5 (pixel centres at integers).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

STRIDE = 2  # input pixels per output cell
_FLOOR = 1e-4  # heatmap values are floored here before their log is taken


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
    """(B, K, h, w) -> (B, K, 3): [x, y] in output cells and the confidence (the peak
    value, in [0, 1]). The peak is refined below a cell by a parabola through the log
    values of it and its neighbours along each axis (exact for a Gaussian peak)."""
    b, k, h, w = heatmaps.shape
    peak, index = heatmaps.flatten(2).max(dim=-1)
    iy, ix = index // w, index % w
    logs = F.pad(heatmaps.clamp(min=_FLOOR), (1, 1, 1, 1), value=_FLOOR).log()
    bi = torch.arange(b, device=heatmaps.device)[:, None]
    ki = torch.arange(k, device=heatmaps.device)[None, :]

    def at(dy: int, dx: int) -> torch.Tensor:
        return logs[bi, ki, iy + 1 + dy, ix + 1 + dx]

    centre = at(0, 0)
    offsets = []
    for before, after in ((at(0, -1), at(0, 1)), (at(-1, 0), at(1, 0))):
        curvature = before - 2 * centre + after
        step = torch.where(curvature < 0, 0.5 * (before - after) / curvature.clamp(max=-1e-6), 0.0)
        offsets.append(step.clamp(-0.5, 0.5))
    xy = torch.stack([ix + offsets[0], iy + offsets[1]], dim=-1).to(heatmaps.dtype)
    return torch.cat([xy, peak.clamp(0, 1)[..., None]], dim=-1)
