"""Checkpoints: the network weights with everything needed to rebuild and trust them."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import torch

from tracker.config import DenoiserConfig
from tracker.networks import Denoiser


def save_checkpoint(path: str | Path, model: Denoiser, **extra: Any) -> None:
    """Atomically write weights, the model config, and provenance (`extra`: training
    config, step, optimiser state, data, code version...)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": "rewind.checkpoint/1", "model_config": model.config.to_dict(),
               "state_dict": model.state_dict(), **extra}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path) -> tuple[Denoiser, dict[str, Any]]:
    """The model, rebuilt from the file alone, and the file's other entries."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such checkpoint") from None
    if not isinstance(payload, dict) or payload.get("format") != "rewind.checkpoint/1":
        raise ValueError(f"{path}: not a REWIND checkpoint")
    model = Denoiser(DenoiserConfig.from_dict(payload["model_config"]))
    model.load_state_dict(payload["state_dict"])
    return model.eval(), payload


def command_line() -> str:
    return " ".join(["rewind", *sys.argv[1:]]) if sys.argv and sys.argv[0].endswith("rewind") else " ".join(sys.argv)
