"""Heatmap-network checkpoints: weights, the network config and provenance."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from body.checkpoint_file import load_payload, save_payload
from vision.config import HeatmapNetConfig
from vision.network import HeatmapNet

FORMAT = "rewind.heatmap-net/1"


def save_checkpoint(path: str | Path, model: HeatmapNet, **extra: Any) -> None:
    save_payload(path, {"format": FORMAT, "model_config": model.config.to_dict(), "state_dict": model.state_dict(),
                        **extra})


def load_checkpoint(path: str | Path) -> tuple[HeatmapNet, dict[str, Any]]:
    """The network in eval mode, rebuilt from the file alone, and the file's other entries."""
    payload = load_payload(path, FORMAT, "heatmap-network")
    model = HeatmapNet(HeatmapNetConfig.from_dict(payload["model_config"]))
    model.load_state_dict(payload["state_dict"])
    return model.eval(), payload
