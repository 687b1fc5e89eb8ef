"""The noise schedule and DDIM sampler, apart from any network (diffusers-style).

DDPM forward process with K = 1000 steps; the network predicts the clean signal x0. The
paper states "cosine scheduling from beta_1 = 1e-4 to beta_K = 0.02": the betas here
follow a half-cosine ramp between those two values.
"""

from __future__ import annotations

import math

import torch

from tracker.config import DiffusionConfig


class NoiseSchedule:
    def __init__(self, config: DiffusionConfig = DiffusionConfig()) -> None:
        self.config = config
        k = torch.arange(config.steps, dtype=torch.float64) / max(1, config.steps - 1)
        betas = config.beta_start + (config.beta_end - config.beta_start) * 0.5 * (1 - torch.cos(math.pi * k))
        self.alphas_cumprod = torch.cumprod(1.0 - betas, dim=0).float()  # index k-1 for step k

    @property
    def steps(self) -> int:
        return self.config.steps

    def alpha_bar(self, k: torch.Tensor) -> torch.Tensor:
        """(B,) integer steps in [1, K] -> (B,) cumulative signal rate; step 0 is 1."""
        a = self.alphas_cumprod.to(k.device)[(k - 1).clamp(min=0)]
        return torch.where(k > 0, a, torch.ones_like(a))

    def add_noise(self, x0: torch.Tensor, k: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """q(x_k | x0) for x0 (B, ...) and steps k (B,)."""
        a = self.alpha_bar(k).view(-1, *([1] * (x0.ndim - 1)))
        return a.sqrt() * x0 + (1 - a).sqrt() * noise

    def sample_steps(self, count: int) -> list[int]:
        """The DDIM step sequence from K down, `count` steps long."""
        return [int(round(self.steps * (count - i) / count)) for i in range(count)]

    def ddim_step(self, x_k: torch.Tensor, x0: torch.Tensor, k: int, k_next: int) -> torch.Tensor:
        """Deterministic DDIM (eta = 0) from step k to k_next < k given the x0 estimate."""
        a = self.alpha_bar(torch.tensor([k]))[0]
        a_next = self.alpha_bar(torch.tensor([k_next]))[0]
        eps = (x_k - a.sqrt() * x0) / (1 - a).clamp(min=1e-8).sqrt()
        return a_next.sqrt() * x0 + (1 - a_next).sqrt() * eps
