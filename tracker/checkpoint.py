"""Checkpoints: the network weights with everything needed to rebuild and trust them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from body.checkpoint_file import command_line, load_payload, save_payload
from tracker.bone_lengths import BoneHold
from tracker.config import DenoiserConfig
from tracker.networks import Denoiser

FORMAT = "rewind.checkpoint/1"
__all__ = ["command_line", "load_checkpoint", "save_checkpoint"]


def save_checkpoint(path: str | Path, model: Denoiser, half: bool = False, **extra: Any) -> None:
    """Atomically write weights, the model config, and provenance (`extra`: training
    config, step, optimiser state, data, code version...). `half`: the floating weights as
    float16, for files that are shipped (half the size; loading casts them back)."""
    state = model.state_dict()
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    save_payload(path, {"format": FORMAT, "model_config": model.config.to_dict(), "state_dict": state, **extra})


def load_checkpoint(path: str | Path) -> tuple[Denoiser, dict[str, Any]]:
    """The model, rebuilt from the file alone (with its bone hold, where calibrated), and
    the file's other entries."""
    payload = load_payload(path, FORMAT, "REWIND")
    model = Denoiser(DenoiserConfig.from_dict(payload["model_config"]))
    model.load_state_dict(payload["state_dict"])
    if "bone_hold" in payload:  # written by `rewind calibrate-hold`
        model.bone_hold = BoneHold.from_dict(payload["bone_hold"])
    return model.eval(), payload
