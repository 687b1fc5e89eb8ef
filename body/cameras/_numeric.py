"""Numeric helpers shared by the lens models: polynomials and a batched Newton solver."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch


def polyval(coeffs: Sequence[float], x: torch.Tensor) -> torch.Tensor:
    """Evaluate sum_i coeffs[i] * x**i (ascending coefficients) by Horner's rule."""
    acc = torch.full_like(x, coeffs[-1])
    for c in reversed(coeffs[:-1]):
        acc = acc * x + c
    return acc


def polyder(coeffs: Sequence[float]) -> tuple[float, ...]:
    """Ascending coefficients of the derivative of an ascending polynomial."""
    return tuple(i * c for i, c in enumerate(coeffs))[1:] or (0.0,)


def newton(
    fun: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]],
    x0: torch.Tensor,
    iterations: int,
    lo: float,
    hi: float,
) -> torch.Tensor:
    """Solve fun(x)[0] == 0 elementwise; `fun` returns (f(x), f'(x)).

    The iterations run without autograd, clamped to [lo, hi] so that inputs without a
    root stay finite. One last step is taken with autograd: at a root, the gradient of
    `x - f / f'` is the implicit-function gradient -(df/dp) / f', so the result is
    differentiable at the cost of one evaluation instead of backpropagating through
    every iteration.
    """
    with torch.no_grad():
        x = x0.detach().clamp(lo, hi)
        for _ in range(iterations):
            f, df = fun(x)
            x = (x - f / _nonzero(df)).clamp(lo, hi)
    f, df = fun(x)
    return (x - f / _nonzero(df)).clamp(lo, hi)


def _nonzero(df: torch.Tensor) -> torch.Tensor:
    # f' vanishes only outside a model's valid range; keep those elements finite
    tiny = torch.finfo(df.dtype).tiny
    return torch.where(df.abs() > tiny, df, tiny)
