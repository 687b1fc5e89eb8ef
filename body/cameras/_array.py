"""The torch/numpy boundary of the camera package.

Every public camera function computes in torch (batched, differentiable) and accepts
numpy arrays as well; it returns numpy when no input was a tensor, so callers get back
the type they gave.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

Array = torch.Tensor | np.ndarray


def to_torch(arrays: Sequence[Any]) -> tuple[list[torch.Tensor], Callable[[torch.Tensor], Array]]:
    """Convert inputs to tensors of one floating dtype and device.

    The dtype is the promotion of the floating inputs (float64 for integer-only numpy
    input, torch's default dtype for integer-only tensors). Returns the tensors and a
    `restore` function mapping an output tensor back to the callers' array type.
    """
    tensors = [a for a in arrays if isinstance(a, torch.Tensor)]
    as_numpy = not tensors
    # torch.tensor copies: numpy inputs may be read-only, and callers keep theirs intact
    converted = [a if isinstance(a, torch.Tensor) else torch.tensor(np.asarray(a)) for a in arrays]
    floating = [t.dtype for t in converted if t.is_floating_point()]
    if floating:
        dtype = floating[0]
        for other in floating[1:]:
            dtype = torch.promote_types(dtype, other)
    else:
        dtype = torch.float64 if as_numpy else torch.get_default_dtype()
    device = tensors[0].device if tensors else torch.device("cpu")
    converted = [t.to(dtype=dtype, device=device) for t in converted]

    def restore(x: torch.Tensor) -> Array:
        return x.detach().cpu().numpy() if as_numpy else x

    return converted, restore


def require_trailing(x: torch.Tensor, trailing: tuple[int, ...], name: str) -> None:
    """Raise ValueError unless `x.shape` ends with `trailing`."""
    if x.ndim < len(trailing) or tuple(x.shape[x.ndim - len(trailing):]) != trailing:
        shape = "(..., " + ", ".join(map(str, trailing)) + ")"
        raise ValueError(f"{name}: expected shape {shape}, got {tuple(x.shape)}")


def safe_sqrt(x: torch.Tensor) -> torch.Tensor:
    """sqrt with a finite gradient at 0 (where it returns 0 and a zero gradient)."""
    positive = x > 0
    return torch.where(positive, torch.where(positive, x, 1.0).sqrt(), 0.0)
