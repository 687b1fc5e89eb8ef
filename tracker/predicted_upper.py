"""The body model's own upper bodies on a benchmark split, for a hand model that learns
from the upper bodies it meets in the cascade.

The hand model orients the fingers by the upper body it is given. Trained on the true
upper body (the paper), it trusts that body's forearms, and in the cascade it meets the
body model's errors instead. `predict_split_upper` stores the body model's offline
prediction of every clip's upper body (`predicted_upper.npy` in each shard, world
coordinates), which `rewind distill --upper-from predicted` then trains on.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from body.cameras import load_rig
from synth.dataset import PREDICTED_UPPER as FILE
from synth.dataset import split_shards
from tracker.checkpoint import load_checkpoint
from tracker.inference import Tracker
from tracker.networks import UPPER_BODY

RECORD = "predicted_upper.json"  # per split: which body model, and how far off it is


def predict_split_upper(root: str | Path, split: str, body_path: str | Path, seed: int = 0,
                        progress: bool = True) -> dict:
    """Write `predicted_upper.npy` into every shard of `root/split` that lacks one, from
    the body model at `body_path` without an identity prior (as the Table 1 student row
    tracks), and `root/split/predicted_upper.json`. Returns that record."""
    from body.progress import progress_bar
    from body.provenance import code_version, file_digest

    root = Path(root)
    shards = split_shards(root, split)
    if not shards:
        raise FileNotFoundError(f"{root / split}: no shards; build the split with `rewind synth dataset`")
    record_path = root / split / RECORD
    if record_path.exists():
        recorded = json.loads(record_path.read_text())
        if recorded["body_digest"] != file_digest(Path(body_path)):
            raise ValueError(f"{root / split} holds upper bodies predicted by another body model "
                             f"({recorded['body']}); remove its {FILE} files to predict them again")
    body, info = load_checkpoint(body_path)
    if body.config.part != "body":
        raise ValueError(f"{body_path} is a {body.config.part} model, not a body model")
    tracker = Tracker(body, None, load_rig(root / "rig.json"), info.get("sample_steps", 10), seed=seed)
    total, count = 0.0, 0
    for k, shard in enumerate(progress_bar(shards, desc=f"predict upper bodies of {split}", unit="shard",
                                           disable=not progress)):
        keypoints = np.load(shard / "keypoints.npy", mmap_mode="r")
        if not (shard / FILE).exists():
            detections = np.load(shard / "detections.npy", mmap_mode="r")
            poses = np.load(shard / "camera_poses.npy", mmap_mode="r")
            upper = []
            for n in range(len(detections)):
                tracker.reset(None, sequence=k * 1000 + n)
                pred = tracker.run_offline(torch.as_tensor(np.array(detections[n])), torch.as_tensor(np.array(poses[n])))
                upper.append(pred[:, UPPER_BODY].numpy().astype(np.float32))
            tmp = shard / (FILE + ".partial")
            with tmp.open("wb") as f:
                np.save(f, np.stack(upper))
            tmp.rename(shard / FILE)
        error = np.linalg.norm(np.load(shard / FILE) - keypoints[:, :, UPPER_BODY], axis=-1)
        total, count = total + float(error.sum()), count + error.size
    record = {"body": str(body_path), "body_digest": file_digest(Path(body_path)), "seed": seed,
              "upper_body_mpjpe_mm": round(1000 * total / count, 2), "code_version": code_version()}
    record_path.write_text(json.dumps(record, indent=1) + "\n")
    return record
