"""Calibrating a body model's bone hold on held-out clips (`rewind calibrate-hold`).

The hold (`tracker.bone_lengths`) moves each joint as far as the model is unsure of it. How
unsure is measured: the model tracks a validation split with each clip's identity prior,
and its error at each joint, after Procrustes alignment, is that joint's error. The
lengths' softness is then the one, of `SOFTNESS_GRID_M`, whose held output has the lowest
PA-MPJPE body on the same clips. Both are chosen on validation, never on a test split.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from body import skeleton
from body.geometry import procrustes_align
from tracker.bone_lengths import PRIORS_WITH_LENGTHS, BoneHold, hold_bone_lengths, person_bone_lengths
from tracker.evaluation import Method, tracked_clips
from tracker.metrics import pa_mpjpe_body
from tracker.networks import Denoiser

SOFTNESS_GRID_M = (0.001, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.08, 0.12)
BODY = list(skeleton.BODY)


def calibrate(body: Denoiser, steps: int, root: str | Path, split: str = "val", seeds: int = 2,
              max_clips: int | None = None) -> tuple[BoneHold, dict]:
    """The bone hold of `body`, sampled in `steps` steps, measured on `split` of the dataset
    at `root` over `seeds` sampling seeds, and a report: per-joint errors (mm), the PA-MPJPE body (mm) as tracked
    and held at each softness of the grid."""
    if body.config.prior not in PRIORS_WITH_LENGTHS:
        raise ValueError(f"a bone hold needs a body model whose prior gives lengths "
                         f"({', '.join(PRIORS_WITH_LENGTHS)}), not {body.config.prior!r}")
    method = Method("calibration", body, None, body_steps=steps, use_prior=True)
    preds, truths, lengths = [], [], []
    for seed in range(seeds):
        for pred, truth, prior in tracked_clips(method, root, split, seed, max_clips):
            preds.append(pred)
            truths.append(truth)
            lengths.append(torch.as_tensor(person_bone_lengths(body.config.prior, prior)))
    if not preds:
        raise ValueError(f"{root}: the {split} split has no clips to calibrate on")
    # (frames, 16) Procrustes-aligned joint errors (m), as PA-MPJPE body measures them
    errors = torch.cat([(procrustes_align(p[:, BODY], t[:, BODY]) - t[:, BODY]).norm(dim=-1)
                        for p, t in zip(preds, truths)])
    joint_error = errors.square().mean(0).sqrt()
    as_tracked = float(errors.mean() * 1000)  # every clip of a split has the same length
    held = {}
    for softness in SOFTNESS_GRID_M:
        hold = BoneHold(tuple(joint_error.tolist()), softness)
        held[softness] = float(np.mean([pa_mpjpe_body(hold_bone_lengths(p, n, hold), t)
                                        for p, t, n in zip(preds, truths, lengths)]))
    softness = min(held, key=held.get)
    report = {"split": split, "seeds": seeds, "clips": len(preds) // seeds,
              "joint_error_mm": {name: round(float(e) * 1000, 2) for name, e in zip(skeleton.BODY_NAMES, joint_error)},
              "pa_mpjpe_body_mm": {"as tracked": round(as_tracked, 2),
                                   **{f"held, softness {s * 1000:g} mm": round(v, 2) for s, v in held.items()}},
              "softness_m": softness}
    return BoneHold(tuple(float(e) for e in joint_error), softness), report
