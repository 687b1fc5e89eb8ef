"""Training and distillation of the denoisers on the synthetic benchmark.

`train` fits one model (body, hand or joint; any prior) with DDPM x0 prediction and the
paper's losses, or a one-step model at k = K, distilled from a frozen teacher when one
is given. Checkpoints are written every `checkpoint_every` steps and training resumes
from the last one; validation metrics go to `metrics.jsonl` beside it, and the weights
with the best validation MPJPE to `best.pt`. A run stops at its planned steps or when its
CPU budget (`budget_hours`, counted over every resumption) is spent. Under `torchrun`
the model is wrapped in DistributedDataParallel, each process seeing its own share.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from body.cameras import StereoRig, load_rig
from body.provenance import code_version
from synth.dataset import WindowDataset, split_summaries
from tracker import losses
from tracker.augment import enrolment_like, offset_upper
from tracker.checkpoint import command_line, load_checkpoint, save_checkpoint
from tracker.config import DenoiserConfig, DiffusionConfig, TrainConfig
from tracker.diffusion import NoiseSchedule
from tracker.features import (
    camera_features,
    device_poses,
    local_frames,
    observation_features,
    targets,
    to_keypoints,
    to_local,
    upper_body,
)
from tracker.networks import Denoiser

PRIOR_KEY = {"height": "height", "shape": "shape", "bones": "bone_lengths", "exemplar": "exemplars"}


def batch_inputs(batch: dict[str, torch.Tensor], rig: StereoRig, config: DenoiserConfig,
                 upper_from: str = "truth") -> dict[str, Any]:
    """A batch of windows (synth.dataset items) -> the network's inputs and targets. A hand
    model's upper body is the true one, or with `upper_from="predicted"` the body model's
    (the items' predicted_upper); "true_upper" is the true one either way."""
    poses = batch["camera_poses"].float()
    frames = local_frames(device_poses(poses, rig))
    keypoints = batch["keypoints"].float()
    true_upper = upper_body(keypoints, frames) if config.part == "hand" else None
    upper = true_upper
    if config.part == "hand" and upper_from == "predicted":
        if "predicted_upper" not in batch:
            raise ValueError("the data has no predicted upper bodies; write them with `rewind predict-upper`")
        upper = to_local(batch["predicted_upper"].float(), frames)
    return {
        "observations": observation_features(batch["detections"].float(), poses, frames, rig),
        "camera": camera_features(poses, frames),
        "frames": frames,
        "keypoints": keypoints,
        "target": targets(config.part, keypoints, frames),
        "upper": upper,
        "true_upper": true_upper,
        "prior": batch[PRIOR_KEY[config.prior]].float() if config.prior != "none" else None,
        # every prior the batch holds: a teacher conditioned on another prior reads its own
        "priors": {kind: batch[key].float() for kind, key in PRIOR_KEY.items() if key in batch},
    }


def denoise(model, inputs, x_k, k, withheld=None):
    return model(x_k, inputs["observations"], inputs["camera"], k, inputs["upper"], inputs["prior"], withheld)


@torch.no_grad()
def sample(model: Denoiser, inputs: dict[str, Any], schedule: NoiseSchedule, steps: int,
           generator: torch.Generator | None = None) -> torch.Tensor:
    """x0 (B, T, N, 3), in the targets' units, by DDIM from pure noise in `steps` steps
    (offline, causal)."""
    target = inputs["target"]
    b = target.shape[0]
    if not model.config.diffusion:
        return model.denormalize(denoise(model, inputs, torch.zeros_like(target), torch.zeros(b, dtype=torch.long))[0])
    x = torch.randn(target.shape, generator=generator)
    sequence = schedule.sample_steps(steps) + [0]
    for k, k_next in zip(sequence[:-1], sequence[1:]):
        x0 = denoise(model, inputs, x, torch.full((b,), k, dtype=torch.long))[0]
        x = schedule.ddim_step(x, x0, k, k_next) if k_next > 0 else x0
    return model.denormalize(x)


@torch.no_grad()
def set_target_statistics(model: Denoiser, dataset, rig: StereoRig, windows: int = 128) -> None:
    """Per-keypoint mean and overall standard deviation of the targets of `windows`
    windows spread over the training set."""
    picks = torch.linspace(0, len(dataset) - 1, min(windows, len(dataset))).long().tolist()
    batch = torch.utils.data.default_collate([dataset[i] for i in picks])
    target = batch_inputs(batch, rig, model.config)["target"].flatten(0, 1)  # (W T, N, 3)
    mean = target.mean(dim=0)
    model.target_mean.copy_(mean)
    model.target_std.copy_((target - mean).std().clamp(min=1e-6))


def training_losses(model, inputs, schedule: NoiseSchedule, config: TrainConfig, step: int,
                    teacher: Denoiser | None = None, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """The weighted loss terms of one batch."""
    net = model.module if hasattr(model, "module") else model
    target = net.normalize(inputs["target"])
    b = target.shape[0]
    if not net.config.diffusion:
        k = torch.zeros(b, dtype=torch.long)
        x_k = torch.zeros_like(target)
    else:
        k = (torch.full((b,), schedule.steps, dtype=torch.long) if config.one_step
             else torch.randint(1, schedule.steps + 1, (b,), generator=generator))
        noise = torch.randn(target.shape, generator=generator)
        x_k = schedule.add_noise(target, k, noise)
    clean_prior = inputs["prior"]
    if inputs["upper"] is not None and config.upper_noise_m > 0:
        inputs = {**inputs, "upper": offset_upper(inputs["upper"], config.upper_noise_m, generator)}
    if net.config.prior == "exemplar" and config.exemplar_noise:
        inputs = {**inputs, "prior": enrolment_like(clean_prior, config.exemplar_noise_m,
                                                    math.radians(config.exemplar_rotation_deg),
                                                    config.exemplar_swap, generator)}
    withheld = None
    if net.config.prior != "none" and net.config.prior_dropout > 0:
        withheld = torch.rand(b, generator=generator) < net.config.prior_dropout
    pred, frame_pred = denoise(model, inputs, x_k, k, withheld)
    w = config.losses
    late = step >= config.steps * (1 - w.late_fraction)
    terms = {
        "simple": losses.simple(pred, target),
        "vel": (w.late_vel if late else w.vel) * losses.velocity(pred, target),
        "foot": (w.late_foot if late else w.foot) * losses.foot(net.config.part, net.denormalize(pred),
                                                                 inputs["keypoints"], inputs["frames"]),
        "frame": w.frame * losses.simple(frame_pred, target),
    }
    if teacher is not None:
        # the teacher works in its own standardised units
        if config.distill_target == "one-step":
            teacher_k = k
            noisy = schedule.add_noise(teacher.normalize(inputs["target"]), k, noise)
        else:
            teacher_k = torch.full((b,), config.distill_small_k, dtype=torch.long)
            seen = teacher.normalize(net.denormalize(pred.detach()))
            noisy = schedule.add_noise(seen, teacher_k, torch.randn(target.shape, generator=generator))
        with torch.no_grad():
            # the teacher reads the true upper body and clean exemplars: its estimate is the
            # target, not the errors the student is trained to bear
            teacher_prior = (clean_prior if teacher.config.prior == net.config.prior
                             else inputs["priors"].get(teacher.config.prior))  # None for "none"
            teacher_inputs = {**inputs, "upper": inputs["true_upper"], "prior": teacher_prior}
            teacher_out = net.normalize(teacher.denormalize(denoise(teacher, teacher_inputs, noisy, teacher_k,
                                                                    withheld)[0]))
        terms["distill"] = w.distill * losses.distill(pred, teacher_out)
    terms["total"] = sum(terms.values())
    return terms


def _distributed() -> tuple[int, int]:
    if "WORLD_SIZE" in os.environ and int(os.environ["WORLD_SIZE"]) > 1:
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group("gloo" if not torch.cuda.is_available() else "nccl")
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return 0, 1


@torch.no_grad()
def validate(model: Denoiser, loader, rig: StereoRig, schedule: NoiseSchedule, steps: int, seed: int,
             upper_from: str = "truth") -> dict[str, float]:
    """MPJPE (mm) of the model's samples on the validation windows: body keypoints for the
    body and joint models, wrist-relative fingers for the hand model."""
    from tracker.metrics import mpjpe_body, mpjpe_hand

    generator = torch.Generator().manual_seed(seed)
    errors = []
    for batch in loader:
        inputs = batch_inputs(batch, rig, model.config, upper_from)
        x0 = sample(model, inputs, schedule, steps, generator)
        gt = inputs["keypoints"]
        # the hand model's fingers hang from the true wrists here
        body_local = to_local(gt[..., :16, :], inputs["frames"]) if model.config.part == "hand" else None
        pred = to_keypoints(model.config.part, x0, inputs["frames"], body_local)
        errors.append(mpjpe_hand(pred, gt) if model.config.part == "hand" else mpjpe_body(pred, gt))
    return {"val_mpjpe_mm": float(sum(errors) / max(1, len(errors)))}


GROWN_PATHS = ("frame_identity", "exemplar_attention")  # zero-initialised paths a fine-tune may add


def _grown_weight(key: str) -> bool:
    """Whether `key` belongs to a path of GROWN_PATHS (absent from a model without it)."""
    parts = key.split(".")
    return parts[0] == "frame_identity" or key.startswith("identity.null_exemplar") or \
        (parts[0] == "temporal" and parts[2] == "exemplars")


def load_initial_weights(model: Denoiser, init_path: str | Path) -> None:
    """Fine-tuning's start: the weights of `init_path`, a checkpoint of the same model, of
    the same without the frame identity or exemplar attention paths, which then start at
    zero (the same function), or of the same with another identity prior, whose encoder
    (`identity.encode`, the layers that read the prior's own values) then starts fresh."""
    initial, _ = load_checkpoint(init_path)
    new_prior = "none" not in (initial.config.prior, model.config.prior) and initial.config.prior != model.config.prior
    comparable = replace(initial.config, prior=model.config.prior) if new_prior else initial.config
    try:
        comparable = replace(comparable, **{name: getattr(model.config, name) for name in GROWN_PATHS})
    except ValueError:  # a path its prior cannot have: another model
        comparable = None
    if comparable != model.config:
        raise ValueError(f"{init_path} holds another model ({initial.config}), not {model.config}")
    fresh = ("identity.encode.",) if new_prior else ()  # str.startswith(()) is False
    weights = {key: value for key, value in initial.state_dict().items() if not (fresh and key.startswith(fresh))}
    missing, unexpected = model.load_state_dict(weights, strict=False)
    if unexpected or any(not (_grown_weight(key) or key.startswith(fresh)) for key in missing):
        raise ValueError(f"{init_path}: weights do not match the model (missing {missing}, unexpected {unexpected})")


def train(out: str | Path, model_config: DenoiserConfig, config: TrainConfig, teacher_path: str | None = None,
          diffusion: DiffusionConfig = DiffusionConfig(), progress: bool = True, init_path: str | None = None) -> Path:
    """Train (or resume) into `out/model.pt`; returns the checkpoint path. `init_path`:
    start from that checkpoint's weights (fine-tuning; its model config must match)."""
    from body.progress import progress_bar

    if config.exemplar_noise and model_config.prior != "exemplar":
        raise ValueError(f"exemplar noise is for a model with the exemplar prior, not {model_config.prior!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / "model.pt"
    rank, world = _distributed()
    torch.manual_seed(config.seed + rank)
    rig = load_rig(Path(config.data) / "rig.json")
    train_set = WindowDataset(config.data, "train", config.window, stride=max(1, config.window // 2),
                              resample_exemplars=True, seed=config.seed + rank)
    val_set = WindowDataset(config.data, "val", config.window) if (Path(config.data) / "val").is_dir() else None
    sampler = torch.utils.data.DistributedSampler(train_set, world, rank, seed=config.seed) if world > 1 else None
    loader = torch.utils.data.DataLoader(train_set, batch_size=config.batch_size, shuffle=sampler is None,
                                         sampler=sampler, drop_last=len(train_set) > config.batch_size,
                                         generator=torch.Generator().manual_seed(config.seed))
    teacher, teacher_info = (load_checkpoint(teacher_path) if teacher_path else (None, None))
    if teacher is not None:
        teacher.requires_grad_(False)

    model = Denoiser(model_config)
    set_target_statistics(model, train_set, rig)
    if init_path:
        load_initial_weights(model, init_path)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    step, seconds = 0, 0.0
    if checkpoint.exists():
        resumed, payload = load_checkpoint(checkpoint)
        if resumed.config != model_config:
            raise ValueError(f"{checkpoint} holds another model ({resumed.config}); use a new --out")
        model.load_state_dict(resumed.state_dict())
        optimiser.load_state_dict(payload["optimiser"])
        step = payload["step"]
        seconds = payload.get("train_seconds", 0.0)
        torch.set_rng_state(payload["rng"])
    wrapped = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    schedule = NoiseSchedule(diffusion)
    sample_steps = 1 if config.one_step else diffusion.sample_steps
    provenance = {
        "command": command_line(),
        "code_version": code_version(),
        "data": str(config.data),
        "data_summary": split_summaries(config.data),
        "teacher": teacher_path,
        "init": init_path,
        "teacher_code_version": teacher_info.get("code_version") if teacher_info else None,
        "train_config": config.to_dict(),
        "diffusion_config": diffusion.to_dict(),
        "sample_steps": sample_steps,
    }
    bar = progress_bar(total=config.steps, initial=step, desc=f"train {model_config.part}", disable=not progress or rank)
    log = out / "metrics.jsonl"
    best = torch.load(out / "best.pt", weights_only=False)["val_mpjpe_mm"] if (out / "best.pt").exists() else float("inf")
    epoch = 0
    budget_s = float("inf") if config.budget_hours is None else config.budget_hours * 3600
    started = time.time() - seconds  # training time so far, over all the run's resumptions
    while step < config.steps and seconds < budget_s:
        if sampler is not None:
            sampler.set_epoch(epoch)
        for batch in loader:
            if step >= config.steps or seconds >= budget_s:
                break
            model.train()
            # the decay, and the gentler step the raised late velocity and foot weights need
            for group in optimiser.param_groups:
                group["lr"] = config.learning_rate_at(step)
            terms = training_losses(wrapped, batch_inputs(batch, rig, model_config, config.upper_from), schedule, config, step, teacher)
            optimiser.zero_grad()
            terms["total"].backward()
            if config.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.max_grad_norm)
            optimiser.step()
            step += 1
            seconds = time.time() - started
            out_of_budget = seconds >= budget_s
            bar.update(1)
            bar.set_postfix(loss=f"{float(terms['total'].detach()):.4f}")
            if rank == 0 and (step % config.validate_every == 0 or step == config.steps or out_of_budget):
                record = {"step": step, "time": time.time(), "train_seconds": seconds,
                          **{k: float(v.detach()) for k, v in terms.items()}}
                if val_set is not None:
                    model.eval()
                    val_loader = torch.utils.data.DataLoader(val_set, batch_size=config.batch_size)
                    record.update(validate(model, val_loader, rig, schedule, sample_steps, config.seed, config.upper_from))
                    if record["val_mpjpe_mm"] < best:
                        best = record["val_mpjpe_mm"]
                        # the file that is shipped: float16 weights
                        save_checkpoint(out / "best.pt", model, half=True, step=step, val_mpjpe_mm=best,
                                        **provenance)
                with log.open("a") as f:
                    f.write(json.dumps(record) + "\n")
            if rank == 0 and (step % config.checkpoint_every == 0 or step == config.steps or out_of_budget):
                save_checkpoint(checkpoint, model, optimiser=optimiser.state_dict(), step=step,
                                rng=torch.get_rng_state(), train_seconds=seconds, **provenance)
        epoch += 1
    bar.close()
    return checkpoint

