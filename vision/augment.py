"""Photometric augmentation of a batch, so that the networks do not learn the renderer's
exact colours: exposure, contrast, white balance, saturation, blur, sensor noise. Every
image gets its own draw from `generator`; geometry is untouched (the labels stay valid).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Augmentation:
    exposure: tuple[float, float] = (0.5, 1.6)  # gain
    gamma: tuple[float, float] = (0.7, 1.4)
    contrast: tuple[float, float] = (0.6, 1.3)
    channel_gain: float = 0.15  # white balance: each channel's gain within 1 +- this
    saturation: tuple[float, float] = (0.3, 1.4)
    blur_probability: float = 0.4
    blur_sigma: float = 1.2  # px, the strongest blur
    noise_std: tuple[float, float] = (0.0, 0.05)
    grey_probability: float = 0.1  # monochrome cameras exist


def _uniform(low_high, n, generator, device):
    low, high = low_high
    return low + (high - low) * torch.rand(n, 1, 1, 1, generator=generator, device=device)


def augment(images: torch.Tensor, generator: torch.Generator, config: Augmentation = Augmentation()) -> torch.Tensor:
    """(B, 3, H, W) floats in [0, 1] -> augmented, same shape, in [0, 1]."""
    n, device = images.shape[0], images.device
    x = images.clamp(1e-4, 1) ** _uniform(config.gamma, n, generator, device)
    gains = 1 + config.channel_gain * (2 * torch.rand(n, 3, 1, 1, generator=generator, device=device) - 1)
    x = x * _uniform(config.exposure, n, generator, device) * gains
    grey = x.mean(dim=1, keepdim=True)
    x = grey + (x - grey) * _uniform(config.saturation, n, generator, device)
    mono = torch.rand(n, 1, 1, 1, generator=generator, device=device) < config.grey_probability
    x = torch.where(mono, x.mean(dim=1, keepdim=True).expand_as(x), x)
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = mean + (x - mean) * _uniform(config.contrast, n, generator, device)
    # blur: a mix of the image and its strongest blur, so each image gets its own strength
    blurred = _gaussian_blur(x, config.blur_sigma)
    amount = _uniform((0.0, 1.0), n, generator, device) * (
        torch.rand(n, 1, 1, 1, generator=generator, device=device) < config.blur_probability)
    x = x + (blurred - x) * amount
    x = x + torch.randn(x.shape, generator=generator, device=device) * _uniform(config.noise_std, n, generator, device)
    return x.clamp(0, 1)


def _gaussian_blur(x: torch.Tensor, sigma: float) -> torch.Tensor:
    radius = max(1, int(round(2 * sigma)))
    t = torch.arange(-radius, radius + 1, dtype=x.dtype, device=x.device)
    kernel = torch.exp(-(t**2) / (2 * sigma**2))
    kernel = kernel / kernel.sum()
    c = x.shape[1]
    x = F.conv2d(F.pad(x, (radius, radius, 0, 0), mode="replicate"), kernel.view(1, 1, 1, -1).repeat(c, 1, 1, 1),
                 groups=c)
    return F.conv2d(F.pad(x, (0, 0, radius, radius), mode="replicate"), kernel.view(1, 1, -1, 1).repeat(c, 1, 1, 1),
                    groups=c)
