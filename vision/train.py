"""Training a heatmap network on a rendered frame set.

Random batches, augmented (`vision.augment`), AdamW with warm-up and cosine decay.
`last.pt` is written every `checkpoint_every` steps and training resumes from it (the
batches are a function of the seed and the step, so a resumed run sees what an
uninterrupted one would); validation errors go to `metrics.jsonl`, and the weights with
the lowest validation error to `best.pt`.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from body.checkpoint_file import command_line
from body.provenance import code_version
from vision import losses
from vision.augment import augment
from vision.checkpoint import load_checkpoint, save_checkpoint
from vision.config import HeatmapNetConfig, HeatmapTrainConfig
from vision.data import EgoViews, PhotoCrops, frame_set
from vision.evaluation import PCK_BOX, PCK_PIXELS, summary
from vision.heatmaps import decode, to_pixels
from vision.network import HeatmapNet


def step_losses(model: HeatmapNet, batch: dict[str, torch.Tensor], config: HeatmapTrainConfig) -> dict[str, torch.Tensor]:
    out = model(batch["images"])
    terms = {"heatmap": losses.heatmap_loss(out["heatmaps"], batch["keypoints"], batch["valid"], model.config)}
    if model.config.dense:
        terms["depth"] = config.depth_weight * losses.depth_loss(out["depth"], batch["depth"], batch["mask"])
        terms["mask"] = config.mask_weight * losses.mask_loss(out["mask"], batch["mask"])
    terms["total"] = sum(terms.values())
    return terms


@torch.no_grad()
def validate(model: HeatmapNet, data: EgoViews | PhotoCrops, batch_size: int = 64) -> dict[str, float]:
    """2D errors on a frame set: for ego views in the rig's pixels, PCK at `PCK_PIXELS`;
    for photo crops in the crop's pixels, PCK as a share of the person box (`PCK_BOX`)."""
    model.eval()
    preds, trues, valids = [], [], []
    for a in range(0, len(data), batch_size):
        batch = data.batch(np.arange(a, min(a + batch_size, len(data))))
        kp = decode(model(batch["images"])["heatmaps"])
        preds.append(to_pixels(kp[..., :2]).numpy())
        trues.append(batch["keypoints"].numpy())
        valids.append(batch["valid"].numpy())
    model.train()
    pred, true, valid = np.concatenate(preds), np.concatenate(trues), np.concatenate(valids)
    if isinstance(data, EgoViews):
        factor = data.pixel_factor  # rig pixels per input pixel
        return summary(pred * factor, true * factor, valid, thresholds=PCK_PIXELS)
    box = np.array([np.ptp(t[v], axis=0).max() if v.any() else 1.0 for t, v in zip(true, valid)])
    return summary(pred, true, valid, scale=box, thresholds=PCK_BOX)


def train(out: str | Path, net_config: HeatmapNetConfig, config: HeatmapTrainConfig, progress: bool = True,
          stop_at: int | None = None) -> Path:
    """Train (or resume) into `out`; returns the path of the best weights. `stop_at`:
    pause after that step with a checkpoint to resume from (time-sliced training)."""
    from body.progress import progress_bar

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    data = frame_set(config.kind, config.data, net_config)
    val = frame_set(config.kind, config.val_data, net_config) if config.val_data else None
    model = _initial_network(config.init, net_config) if config.init else HeatmapNet(net_config)
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)

    def lr_factor(step: int) -> float:
        if step < config.warmup_steps:
            return (step + 1) / config.warmup_steps
        return 0.5 * (1 + math.cos(math.pi * (step - config.warmup_steps) / max(1, config.steps - config.warmup_steps)))

    scheduler = torch.optim.lr_scheduler.LambdaLR(optimiser, lr_factor)
    step, best = 0, math.inf
    last = out / "last.pt"
    if last.is_file():
        model, payload = load_checkpoint(last)
        model.train()
        optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        optimiser.load_state_dict(payload["optimiser"])
        step, best = payload["step"], payload["best"]
        # constructed at the last step taken, the schedule sets the learning rate of the next
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimiser, lr_factor, last_epoch=step - 1)
    provenance = {"command": command_line(), "train_config": config.to_dict(), "code_version": code_version(),
                  "data": {"train": _frames_meta(config.data), "val": _frames_meta(config.val_data)}}
    model.train()
    log = (out / "metrics.jsonl").open("a")
    bar = progress_bar(total=config.steps, initial=step, desc="train", unit="step", disable=not progress)
    started = time.perf_counter()
    end = config.steps if stop_at is None else min(stop_at, config.steps)
    while step < end:
        rng = np.random.default_rng([config.seed, step])
        batch = data.batch(rng.integers(len(data), size=config.batch_size), rng)
        batch["images"] = augment(batch["images"], torch.Generator().manual_seed(config.seed * 1_000_003 + step))
        terms = step_losses(model, batch, config)
        optimiser.zero_grad(set_to_none=True)
        terms["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimiser.step()
        scheduler.step()
        step += 1
        bar.update(1)
        bar.set_postfix(loss=f"{terms['total'].item():.3f}")
        record = None
        if step % 50 == 0:
            record = {"step": step, "lr": scheduler.get_last_lr()[0], "seconds": round(time.perf_counter() - started, 1),
                      **{k: round(v.item(), 5) for k, v in terms.items()}}
        if val is not None and (step % config.val_every == 0 or step == config.steps):
            metrics = validate(model, val)
            record = {**(record or {"step": step}), "val": metrics}
            if metrics["all_mean"] < best:
                best = metrics["all_mean"]
                save_checkpoint(out / "best.pt", model, step=step, val=metrics, **provenance)
        if record:
            log.write(json.dumps(record) + "\n")
            log.flush()
        if step % config.checkpoint_every == 0 or step == end:
            save_checkpoint(last, model, step=step, best=best, optimiser=optimiser.state_dict(), **provenance)
    bar.close()
    if val is None and step == config.steps:
        save_checkpoint(out / "best.pt", model, step=step, **provenance)
    return out / "best.pt"


def _initial_network(path: str, net_config: HeatmapNetConfig) -> HeatmapNet:
    """The network of the checkpoint at `path`, in training mode, which must be of `net_config`."""
    model, _ = load_checkpoint(path)
    if model.config != net_config:
        raise ValueError(f"{path}: its network ({model.config}) is not the one to train ({net_config})")
    return model.train()


def _frames_meta(root: str | None) -> dict | None:
    if not root:
        return None
    meta = json.loads((Path(root) / "frames.json").read_text())
    return {"path": str(root), "frames": meta["frames"], "frame_set": meta["frame_set"],
            "code_version": meta["code_version"]}
