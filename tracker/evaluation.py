"""Evaluation on a split of the synthetic benchmark: every clip tracked whole, the metrics
of `tracker.metrics` averaged over frames, then over evaluation seeds."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from body.cameras import load_rig
from body.identity import IdentityPrior
from synth.dataset import FIELDS, ExemplarPool, split_shards
from tracker.baselines import mean_pose, triangulate
from tracker.inference import Tracker
from tracker.metrics import checked_metrics
from tracker.networks import Denoiser


@dataclass(frozen=True)
class Method:
    """What to evaluate: a baseline without models (triangulation, or with `mean_pose`
    (56, 3) that local pose at every frame), or a body model with an optional hand model,
    using the identity prior of each clip when `use_prior`."""

    name: str
    body: Denoiser | None = None
    hand: Denoiser | None = None
    body_steps: int = 10
    hand_steps: int = 10
    use_prior: bool = False
    deterministic: bool = False  # one seed suffices (no sampling noise)
    exemplar_noise_m: float = 0.0  # stand-in for exemplars estimated from photos
    # "truth": the clip's true exemplars; "enrolled": those enrolment made from photos of
    # them (`benchmarks.enrolled_exemplars`, files in the split's enrolled/ folder);
    # "tracked-clip": poses of the tracked clip itself (`tracked_clip_exemplars`)
    exemplars: str = "truth"
    exemplar_count: int = 10  # how many of the pool's poses (the supplement's 5 / 10 / 25 study)
    hold_bone_lengths: bool = False  # the output held to the prior's bone lengths (tracker.bone_lengths)
    mean_pose: np.ndarray | None = None


def noisy_exemplars(prior: IdentityPrior, sigma_m: float, seed: int) -> IdentityPrior:
    """The prior with Gaussian noise on its exemplar keypoints (back in canonical form)."""
    from body.identity import canonicalize

    rng = np.random.default_rng(seed)
    return replace(prior, exemplars=canonicalize(prior.exemplars + rng.normal(scale=sigma_m, size=prior.exemplars.shape)))


def training_mean_pose(root: str | Path) -> np.ndarray:
    """(56, 3) the mean local pose of a dataset's training split (the mean-pose baseline)."""
    from tracker.baselines import mean_local_pose

    rig = load_rig(Path(root) / "rig.json")
    shards = split_shards(root, "train")
    if not shards:
        raise FileNotFoundError(f"{root}: no train split to take the mean pose from")
    means, clips = [], []
    for shard in shards:
        keypoints = np.load(shard / "keypoints.npy")
        means.append(mean_local_pose(keypoints, np.load(shard / "camera_poses.npy"), rig))
        clips.append(len(keypoints))  # a split's clips are equally long
    return np.average(means, axis=0, weights=clips)


def clip_prior(prior: IdentityPrior, pool: ExemplarPool | None, identity: int, clip_seed: int,
               exemplar_noise_m: float = 0.0, enrolled: Path | None = None, count: int = 10,
               tracked: np.ndarray | None = None) -> IdentityPrior:
    """The identity prior a clip is tracked with: its exemplars the clip's fixed draw from
    the split's exemplar pool when there is one, or what enrolment made of photos of them
    (the `enrolled` folder), or poses of the clip itself (`tracked`: its (T, 56, 3) world
    keypoints; see `tracked_clip_exemplars`), with noise when asked."""
    if tracked is not None:
        prior = replace(prior, exemplars=tracked_clip_exemplars(tracked, count))
    elif enrolled is not None:
        path = enrolled / f"{identity}-{clip_seed}.npy"
        if not path.exists():
            raise FileNotFoundError(f"{path}: no enrolled exemplars for this clip; run "
                                    f"`python -m benchmarks.enrolled_exemplars` on the split first")
        prior = replace(prior, exemplars=np.load(path).astype(np.float64))
    elif pool is not None:
        prior = replace(prior, exemplars=pool.for_clip(identity, clip_seed, count).astype(np.float64))
    return noisy_exemplars(prior, exemplar_noise_m, identity) if exemplar_noise_m > 0 else prior


def tracked_clip_exemplars(keypoints: np.ndarray, count: int = 10) -> np.ndarray:
    """(T, 56, 3) world keypoints of the clip being tracked -> (count, 56, 3) canonical poses
    at evenly spaced frames of it. No user has these: poses of the very motion being tracked
    are a reference for the most an exemplar set could tell the model of its posture."""
    from body.identity import canonicalize

    frames = np.linspace(0, len(keypoints) - 1, count).round().astype(int)
    return canonicalize(np.asarray(keypoints, dtype=np.float64)[frames])


def split_clips(root: str | Path, split: str):
    """Yield (detections, camera poses, keypoints, identity seed, clip seed) of every clip of a split."""
    for shard in split_shards(root, split):
        arrays = {key: np.load(shard / f"{key}.npy") for key in FIELDS}
        for n in range(len(arrays["keypoints"])):
            yield (arrays["detections"][n], arrays["camera_poses"][n], arrays["keypoints"][n],
                   int(arrays["identity_seed"][n]), int(arrays["clip_seed"][n]))


def tracked_clips(method: Method, root: str | Path, split: str, seed: int = 0, max_clips: int | None = None,
                  piece_frames: int | None = None, detections: list[np.ndarray] | None = None):
    """Yield (prediction (T, 56, 3) float64, truth (T, 56, 3), the clip's identity prior) of
    every clip of `split` tracked by `method` with sampling seed `seed` (see `evaluate`)."""
    rig = load_rig(Path(root) / "rig.json")
    priors = {int(s): IdentityPrior.from_dict(p) for s, p in json.loads((Path(root) / split / "identities.json").read_text()).items()}
    pool = ExemplarPool.load(Path(root) / split, list(priors))
    tracker = None if method.body is None else Tracker(method.body, method.hand, rig, method.body_steps,
                                                       method.hand_steps, seed, hold_bone_lengths=method.hold_bone_lengths)
    for k, (simulated, poses, keypoints, identity, clip_seed) in enumerate(split_clips(root, split)):
        if max_clips is not None and k >= max_clips:
            break
        prior = clip_prior(priors[identity], pool, identity, clip_seed, method.exemplar_noise_m,
                           Path(root) / split / "enrolled" if method.exemplars == "enrolled" else None,
                           method.exemplar_count, keypoints if method.exemplars == "tracked-clip" else None)
        observed = simulated if detections is None else detections[k]
        pieces = range(0, len(observed), piece_frames or len(observed))
        if tracker is None:
            pred = torch.as_tensor(triangulate(observed, poses, rig) if method.mean_pose is None
                                   else mean_pose(poses, rig, method.mean_pose))
        else:
            parts = []
            for piece, start in enumerate(pieces):
                tracker.reset(prior if method.use_prior else None, sequence=k * 1000 + piece)
                window = slice(start, start + (piece_frames or len(observed)))
                parts.append(tracker.run_offline(torch.as_tensor(observed[window]),
                                                 torch.as_tensor(poses[window])).double())
            pred = torch.cat(parts)
        yield pred, torch.as_tensor(keypoints, dtype=torch.float64), prior


def evaluate(method: Method, root: str | Path, split: str, seeds: int = 5, max_clips: int | None = None,
             piece_frames: int | None = None, detections: list[np.ndarray] | None = None) -> dict[str, float]:
    """Mean metrics (mm) of `method` over the clips of `split` and `seeds` sampling seeds;
    with `piece_frames`, each clip is tracked as independent pieces of that length (the
    reference for length generalisation). `detections`: per clip (T, 2, 56, 3), in place
    of the split's simulated ones (e.g. the image front-end's on the rendered clips)."""
    runs = []
    for seed in range(1 if method.deterministic or method.body is None else seeds):
        totals, frames = {}, {}
        for pred, keypoints, _ in tracked_clips(method, root, split, seed, max_clips, piece_frames, detections):
            metrics, _ = checked_metrics(pred, keypoints)
            for key, value in metrics.items():
                # undefined: the foot metrics of a clip whose true feet never touch the floor,
                # the hand metrics of a body model tracked without a hand model
                if value is not None:
                    totals[key] = totals.get(key, 0.0) + value * len(keypoints)
                    frames[key] = frames.get(key, 0) + len(keypoints)
        runs.append({key: value / frames[key] for key, value in totals.items()})
    return {key: float(np.mean([r[key] for r in runs])) for key in runs[0]} | {"seeds": len(runs)}
