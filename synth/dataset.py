"""The synthetic benchmark on disk, and torch datasets of T-frame windows over it.

Layout written by `build_dataset`:

    DIR/dataset.json                  the benchmark config, counts, code version
    DIR/rig.json                      the rig every clip uses
    DIR/{split}/identities.json       identity seed -> ground-truth identity prior
    DIR/{split}/shard-00000/*.npy     one array per field, clips stacked (memory-mappable):
        keypoints (N, T, 56, 3)       world ground truth, metres
        camera_poses (N, T, 2, 4, 4)  camera-to-world as a tracker receives them
        detections (N, T, 2, 56, 3)   simulated detector output [u, v, confidence]
        visible (N, T, 2, 56)         true visibility (field of view and self-occlusion)
        identity_seed, clip_seed (N,), source (N,) "procedural" | the motion files performed,
                                      joined by "|" (short captures are chained)
        style, content (N,)           the motion files' labels ("" for procedural clips)
    DIR/{split}/exemplar_pool.npy     (I, P, 56, 3) canonical poses of each identity, from
                                      clips of theirs that no split tracks (`exemplar_clips`)

A shard appears atomically (written aside, then renamed), so an interrupted build
resumes where it stopped. `OnTheFlyWindows` makes the same items without any files.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from body.cameras import save_rig
from body.identity import IdentityPrior
from body.provenance import code_version
from synth.motion_library import MotionFile, MotionFolder, motion_files, share_of
from synth.performance import BLEND_FRAMES
from synth.observations import DetectorNoise
from synth.rig import PoseNoise, default_rig
from synth.shards import finished_shards, write_shard

if TYPE_CHECKING:
    from synth.motion import Motion
    from synth.simulate import SimulatedClip

# The motion share of the files whose style or content no training clip may perform.
NOVEL = "novel"
# Exemplar pools: reserved clips of this many frames, one pose kept every POOL_STRIDE
# frames, from clip seeds no tracked clip uses.
POOL_CLIP_FRAMES = 128
POOL_STRIDE = 4
POOL_FIRST_CLIP_SEED = 1_000_000
FIELDS = ("keypoints", "camera_poses", "detections", "visible", "identity_seed", "clip_seed", "source", "style",
          "content")
PREDICTED_UPPER = "predicted_upper.npy"  # optional per shard: (N, T, 8, 3), see tracker.predicted_upper


@dataclass(frozen=True)
class SplitConfig:
    identities: int
    first_identity_seed: int
    clips_per_identity: int
    clip_frames: int
    first_clip_seed: int = 0
    sources: tuple[str, ...] = ("procedural", "mocap")
    # the share of motion files this split draws from (a key of BenchmarkConfig.motion_shares);
    # None: every file
    motion_share: str | None = None

    def __post_init__(self) -> None:
        unknown = [s for s in self.sources if s not in ("procedural", "mocap")]
        if unknown:
            raise ValueError(f"unknown clip source(s) {', '.join(unknown)}: use procedural and/or mocap")

    def identity_seeds(self) -> list[int]:
        return list(range(self.first_identity_seed, self.first_identity_seed + self.identities))


@dataclass(frozen=True)
class BenchmarkConfig:
    name: str
    splits: dict[str, SplitConfig]
    fps: float = 30.0
    # share of clips from motion capture, drawn from the files of `motion_dirs`; clips fall
    # back to the procedural source where no file is found (the data is optional)
    mocap_fraction: float = 0.5
    motion_dirs: tuple[MotionFolder, ...] = (MotionFolder("mocap/bandai_namco_1"),)
    # motion files split into named shares by a stable hash of their names (share -> fraction),
    # so that splits drawing from different shares never perform the same source file
    motion_shares: dict[str, float] = field(default_factory=dict)
    # files with one of these styles or contents form the share "novel" and no other share
    novel_styles: tuple[str, ...] = ()
    novel_contents: tuple[str, ...] = ()
    # each identity performs the files of one style label only (its own way of moving, drawn
    # per identity from the labels of its split's files), on top of its posture and carriage
    identity_styles: bool = False
    # reserved clips per identity whose poses are its exemplars (0: the exemplars of the
    # identity prior, from a procedural motion reserved for them)
    exemplar_clips: int = 0
    render: bool = False
    pose_noise: PoseNoise = field(default_factory=PoseNoise)
    detector: DetectorNoise = field(default_factory=DetectorNoise)
    shard_clips: int = 32

    @classmethod
    def load(cls, path: str | Path) -> BenchmarkConfig:
        import yaml

        try:
            return cls.from_dict(yaml.safe_load(Path(path).read_text()))
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchmarkConfig:
        data = dict(data)
        try:
            splits = {
                name: SplitConfig(**{k: tuple(v) if k == "sources" else v for k, v in split.items()})
                for name, split in data.pop("splits").items()
            }
            return cls(
                splits=splits,
                pose_noise=PoseNoise(**data.pop("pose_noise", {})),
                motion_dirs=tuple(MotionFolder(**d) if isinstance(d, dict) else MotionFolder(d)
                                  for d in data.pop("motion_dirs", ["mocap/bandai_namco_1"])),
                detector=DetectorNoise(**{k: tuple(v) if isinstance(v, list) else v
                                          for k, v in data.pop("detector", {}).items()}),
                novel_styles=tuple(data.pop("novel_styles", ())),
                novel_contents=tuple(data.pop("novel_contents", ())),
                **data,
            )
        except (TypeError, KeyError, AttributeError) as e:
            raise ValueError(f"not a benchmark config ({e})") from None

    def __post_init__(self) -> None:
        if NOVEL in self.motion_shares:
            raise ValueError(f"motion share {NOVEL!r} is made of novel_styles and novel_contents; name the others otherwise")
        defined = set(self.motion_shares) | ({NOVEL} if self.novel_styles or self.novel_contents else set())
        unknown = {n: s.motion_share for n, s in self.splits.items()
                   if s.motion_share is not None and s.motion_share not in defined}
        if unknown:
            raise ValueError(f"split(s) {', '.join(unknown)} draw from motion share(s) {', '.join(map(str, unknown.values()))} "
                             f"that motion_shares does not define")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def data_root() -> Path:
    """`REWIND_DATA`, else the shared data folder beside the checkout."""
    return Path(os.environ.get("REWIND_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


class ClipMaker:
    """Makes the clips of a benchmark, one (identity, clip seed) at a time."""

    def __init__(self, config: BenchmarkConfig, body=None) -> None:
        from body.models.anny_model import AnnyBody

        self.config = config
        self.body = body or AnnyBody()
        self.rig = default_rig()
        self.motion_files: list[MotionFile] = [f for d in config.motion_dirs for f in motion_files(d, data_root())]
        novel = [f for f in self.motion_files if f.style in config.novel_styles or f.content in config.novel_contents]
        novel_paths = {f.path for f in novel}
        familiar = [f for f in self.motion_files if f.path not in novel_paths]
        self._shares = {name: [f for f in familiar if share_of(f, config.motion_shares) == name]
                        for name in config.motion_shares}
        self._shares[NOVEL] = novel
        self._identities: dict[int, Any] = {}
        self._priors: dict[int, IdentityPrior] = {}

    def identity(self, seed: int):
        from synth.identity import SyntheticIdentity

        if seed not in self._identities:
            self._identities[seed] = SyntheticIdentity.from_seed(seed, self.body)
        return self._identities[seed]

    def prior(self, seed: int) -> IdentityPrior:
        if seed not in self._priors:
            self._priors[seed] = self.identity(seed).prior(self.body)
        return self._priors[seed]

    def files(self, identity_seed: int, share: str | None = None) -> list[MotionFile]:
        """The motion files the identity may perform: those of `share` (every file when
        None), and with `identity_styles` only those of the identity's own style label."""
        files = self.motion_files if share is None else self._shares[share]
        if not self.config.identity_styles:
            return files
        counts = Counter(f.style for f in files if f.style)
        if not counts:
            raise ValueError("identity_styles needs motion files with style labels (a folder's `labels`)")
        from synth.identity import stream

        # weighted by the square root of the label's file count: the large dataset's labels
        # dominate, the small one's (a few files each) still appear
        labels = sorted(counts)
        weights = np.sqrt([counts[label] for label in labels])
        label = labels[int(stream(identity_seed, "real-style").choice(len(labels), p=weights / weights.sum()))]
        return [f for f in files if f.style == label]

    def motion(self, identity_seed: int, clip_seed: int, frames: int, sources: tuple[str, ...],
               share: str | None = None) -> tuple[Motion, list[MotionFile]]:
        """The clip's motion performed by the identity, and the motion files it came from
        (none: the procedural source); files from the motion `share` only, when given.
        Captures shorter than the clip are chained with more of the identity's files."""
        from synth.grounding import ground_motion
        from synth.performance import chain
        from synth.retarget import file_motion

        identity = self.identity(identity_seed)
        rng = np.random.default_rng([identity_seed, 7, clip_seed])
        files = self.files(identity_seed, share) if "mocap" in sources else []
        if files and rng.random() < self.config.mocap_fraction:
            parts, used = [], []
            while sum(len(p) for p in parts) - BLEND_FRAMES * max(0, len(parts) - 1) < frames:
                file = files[rng.integers(len(files))]
                if used and file == used[-1] and len(files) > 1:
                    continue  # a take never follows itself
                # each part its own finger stream
                part = file_motion(self.body, identity, None, clip_seed * 1000 + len(parts), file.path, file.asf)
                if len(part) >= 2 * BLEND_FRAMES:
                    parts.append(part)
                    used.append(file)
            performed = parts[0] if len(parts) == 1 else ground_motion(self.body, identity.shape_tensor(), chain(parts))
            start = int(rng.integers(len(performed) - frames + 1))
            return performed.window(start, start + frames), used
        return identity.natural_motion(self.body, frames / self.config.fps, clip_seed), []

    def simulate(self, identity_seed: int, clip_seed: int, motion: Motion, render: bool) -> SimulatedClip:
        from synth.simulate import SimulationConfig, simulate

        return simulate(
            self.body, self.identity(identity_seed), motion, clip_seed,
            SimulationConfig(pose_noise=self.config.pose_noise, detector=self.config.detector),
            rig=self.rig, render=render, prior=self.prior(identity_seed),
        )

    def make(self, identity_seed: int, clip_seed: int, frames: int, sources: tuple[str, ...],
             share: str | None = None) -> dict[str, Any]:
        motion, files = self.motion(identity_seed, clip_seed, frames, sources, share)
        sim = self.simulate(identity_seed, clip_seed, motion, self.config.render)
        return {
            "keypoints": sim.keypoints.astype(np.float32),
            "camera_poses": sim.camera_poses.astype(np.float32),
            "detections": sim.observations["detections"].astype(np.float32),
            "visible": sim.observations["visible"],
            "identity_seed": identity_seed,
            "clip_seed": clip_seed,
            "source": "|".join(f.path.name for f in files) if files else "procedural",
            "style": "|".join(f.style for f in files),
            "content": "|".join(f.content for f in files),
        }

    def pool_motions(self, identity_seed: int, split: SplitConfig) -> list[Motion]:
        """The identity's `exemplar_clips` reserved clips, performed like its tracked clips
        (same sources and motion share), from clip seeds no tracked clip uses."""
        return [self.motion(identity_seed, POOL_FIRST_CLIP_SEED + j, POOL_CLIP_FRAMES, split.sources,
                            split.motion_share)[0] for j in range(self.config.exemplar_clips)]

    def exemplar_pool(self, identity_seed: int, split: SplitConfig) -> np.ndarray:
        """(P, 56, 3) canonical poses of the identity: every POOL_STRIDE-th frame of its
        reserved clips."""
        from body.identity import canonicalize
        from synth.grounding import pose_sequence

        shape = self.identity(identity_seed).shape_tensor()
        return np.concatenate([canonicalize(pose_sequence(self.body, shape, m)[::POOL_STRIDE])
                               for m in self.pool_motions(identity_seed, split)]).astype(np.float32)

    def pool_poses(self, identity_seed: int, split: SplitConfig, indices: np.ndarray) -> Motion:
        """The pool poses `indices` (rows of `exemplar_pool`) as a motion of len(indices)
        frames: what a photo of each would show."""
        from synth.motion import Motion

        motions = self.pool_motions(identity_seed, split)
        per_clip = -(-POOL_CLIP_FRAMES // POOL_STRIDE)
        frames = [(int(i) // per_clip, (int(i) % per_clip) * POOL_STRIDE) for i in indices]
        return Motion(np.stack([motions[c].rotations[f] for c, f in frames]),
                      np.stack([motions[c].translation[f] for c, f in frames]), self.config.fps)


def split_jobs(split: SplitConfig) -> list[tuple[int, int]]:
    """(identity seed, clip seed) of every clip of a split, in a fixed order."""
    return [(s, split.first_clip_seed + c) for s in split.identity_seeds() for c in range(split.clips_per_identity)]


def build_dataset(out: str | Path, config: BenchmarkConfig, splits: list[str] | None = None, progress=True) -> Path:
    """Write (or finish writing) the benchmark under `out`."""
    from body.progress import progress_bar as tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    maker = ClipMaker(config)
    save_rig(maker.rig, out / "rig.json")
    summary = {"config": config.to_dict(), "code_version": code_version(), "motion_files": len(maker.motion_files),
               "splits": {}}
    for name in splits or list(config.splits):
        split = config.splits[name]
        folder = out / name
        folder.mkdir(exist_ok=True)
        jobs = split_jobs(split)
        shards = [jobs[a : a + config.shard_clips] for a in range(0, len(jobs), config.shard_clips)]
        bar = tqdm(total=len(jobs), desc=f"{name}", unit="clip", disable=not progress)
        for k, shard in enumerate(shards):
            final = folder / f"shard-{k:05d}"
            if not final.exists():
                clips = []
                for identity_seed, clip_seed in shard:
                    clips.append(maker.make(identity_seed, clip_seed, split.clip_frames, split.sources,
                                            split.motion_share))
                    bar.update(1)
                _write_shard(final, clips)
            else:
                bar.update(len(shard))
        bar.close()
        priors = {str(s): maker.prior(s).to_dict() for s in split.identity_seeds()}
        (folder / "identities.json").write_text(json.dumps(priors))
        if config.exemplar_clips and not (folder / ExemplarPool.FILE).exists():
            pool = np.stack([maker.exemplar_pool(s, split) for s in split.identity_seeds()])
            tmp = folder / (ExemplarPool.FILE + ".partial")
            with tmp.open("wb") as f:
                np.save(f, pool)
            tmp.rename(folder / ExemplarPool.FILE)
        summary["splits"][name] = {"clips": len(jobs), "frames_per_clip": split.clip_frames, "shards": len(shards)}
    sources = {name: split_sources(out, name) for name in summary["splits"]}
    for name, used in sources.items():
        summary["splits"][name].update(source_shares(used, sources.get("train") if name != "train" else None))
    (out / "dataset.json").write_text(json.dumps(summary, indent=1))
    return out


def split_summaries(root: str | Path) -> dict | None:
    """The counts per split that dataset.json records (clips, frames, sources), or None
    for a dataset without one: what a model trained or averaged on it records."""
    path = Path(root) / "dataset.json"
    return json.loads(path.read_text()).get("splits") if path.is_file() else None


def split_shards(root: Path, split: str) -> list[Path]:
    """The finished shards of a split on disk, in the clips' order."""
    return finished_shards(Path(root) / split)


def split_sources(root: Path, split: str) -> np.ndarray:
    """(N,) the source of every clip of a split on disk: "procedural" or a motion file name."""
    shards = split_shards(root, split)
    return np.concatenate([np.load(p / "source.npy") for p in shards]) if shards else np.array([], dtype=str)


def source_shares(sources: np.ndarray, train: np.ndarray | None) -> dict[str, float]:
    """The share of a split's clips (and so frames: a split's clips are of one length) that
    are motion capture and procedural, and, beside a training split, the share of its
    clips that perform a motion file some training clip performs too."""
    mocap = sources != "procedural"
    out = {"mocap_share": round(float(mocap.mean()), 4) if len(sources) else 0.0,
           "procedural_share": round(float((~mocap).mean()), 4) if len(sources) else 0.0}
    if train is not None:
        seen = {name for clip in train[train != "procedural"].tolist() for name in clip.split("|")}
        shared = [any(name in seen for name in clip.split("|")) for clip in sources.tolist()]
        out["shares_motion_file_with_train"] = round(float(np.mean(shared)), 4) if len(sources) else 0.0
    return out


def _write_shard(final: Path, clips: list[dict[str, Any]]) -> None:
    write_shard(final, ((key, np.stack([np.asarray(c[key]) for c in clips])) for key in FIELDS))


# -- torch datasets ---------------------------------------------------------------------


def prior_tensors(prior: IdentityPrior) -> dict[str, torch.Tensor]:
    """The four identity priors a tracker may be conditioned on."""
    return {
        "height": torch.tensor([prior.height_m], dtype=torch.float32),
        "shape": torch.tensor(prior.shape, dtype=torch.float32),
        "bone_lengths": torch.as_tensor(prior.bone_lengths, dtype=torch.float32),
        "exemplars": torch.as_tensor(prior.exemplars, dtype=torch.float32),
    }


class ExemplarPool:
    """A split's exemplar pools (`exemplar_pool.npy`): poses of each identity from clips of
    theirs that are never tracked. A clip's exemplars are `count` of them, one from each
    of `count` equal stretches of the pool (the pool runs in time order, so they spread
    over all the person did): fixed per clip for evaluation, or drawn anew per window."""

    FILE = "exemplar_pool.npy"

    def __init__(self, poses: np.ndarray, identity_seeds: list[int]) -> None:
        self.poses = poses  # (I, P, 56, 3)
        self.row = {s: k for k, s in enumerate(identity_seeds)}

    @classmethod
    def load(cls, folder: Path, identity_seeds: list[int]) -> ExemplarPool | None:
        """The pools of a split folder; None when the dataset has none (exemplars from the priors)."""
        path = folder / cls.FILE
        return cls(np.load(path), identity_seeds) if path.exists() else None

    def indices(self, identity_seed: int, rng: np.random.Generator, count: int = 10) -> np.ndarray:
        """(count,) rows of the identity's pool, one from each of `count` equal stretches."""
        edges = np.linspace(0, self.poses.shape[1], count + 1).astype(int)
        return np.array([int(rng.integers(a, max(a + 1, b))) for a, b in zip(edges[:-1], edges[1:])])

    def clip_indices(self, identity_seed: int, clip_seed: int, count: int = 10) -> np.ndarray:
        """The rows of the clip's fixed exemplars (the same for every evaluation)."""
        return self.indices(identity_seed, np.random.default_rng([identity_seed, clip_seed, 11]), count)

    def draw(self, identity_seed: int, rng: np.random.Generator, count: int = 10) -> np.ndarray:
        """(count, 56, 3) exemplars of the identity, drawn anew."""
        return self.poses[self.row[identity_seed], self.indices(identity_seed, rng, count)]

    def for_clip(self, identity_seed: int, clip_seed: int, count: int = 10) -> np.ndarray:
        """(count, 56, 3) the clip's fixed exemplars."""
        return self.poses[self.row[identity_seed], self.clip_indices(identity_seed, clip_seed, count)]


class WindowDataset(torch.utils.data.Dataset):
    """T-frame windows of a split on disk, with their identity's priors.

    Items: keypoints (T, 56, 3), camera_poses (T, 2, 4, 4), detections (T, 2, 56, 3),
    visible (T, 2, 56), height (1,), shape (6,), bone_lengths (52,), exemplars (10, 56, 3),
    and predicted_upper (T, 8, 3) where the split has the body model's upper bodies.
    With an exemplar pool the exemplars are the clip's fixed ones, or with
    `resample_exemplars` a new draw for every item (so that an identity's exemplars
    cannot be memorised as a code), from the generator seeded by `seed`.
    """

    def __init__(self, root: str | Path, split: str, window: int, stride: int | None = None,
                 resample_exemplars: bool = False, seed: int = 0) -> None:
        folder = Path(root) / split
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such split; build it with `rewind synth dataset`")
        shards = split_shards(root, split)
        self.shards = [{key: np.load(shard / f"{key}.npy", mmap_mode="r") for key in FIELDS} for shard in shards]
        # the body model's upper bodies (`tracker.predicted_upper`), where every shard has them
        predicted = [(shard / PREDICTED_UPPER).exists() for shard in shards]
        if any(predicted) and not all(predicted):
            raise ValueError(f"{folder}: only {sum(predicted)} of {len(shards)} shards have {PREDICTED_UPPER}; "
                             "finish predicting them (`rewind predict-upper`)")
        if all(predicted):
            for shard, arrays in zip(shards, self.shards):
                arrays["predicted_upper"] = np.load(shard / PREDICTED_UPPER, mmap_mode="r")
        priors = json.loads((folder / "identities.json").read_text())
        self.priors = {int(s): prior_tensors(IdentityPrior.from_dict(p)) for s, p in priors.items()}
        self.pool = ExemplarPool.load(folder, [int(s) for s in priors])
        self.rng = np.random.default_rng(seed) if resample_exemplars else None
        self.window = window
        stride = stride or window
        self.index = [
            (k, n, start)
            for k, shard in enumerate(self.shards)
            for n in range(len(shard["keypoints"]))
            for start in range(0, shard["keypoints"].shape[1] - window + 1, stride)
        ]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        k, n, start = self.index[i]
        shard = self.shards[k]
        window = slice(start, start + self.window)
        item = {key: torch.as_tensor(np.array(shard[key][n, window]))
                for key in (*FIELDS[:4], "predicted_upper") if key in shard}
        identity = int(shard["identity_seed"][n])
        item.update(self.priors[identity])
        if self.pool is not None:
            exemplars = (self.pool.draw(identity, self.rng) if self.rng is not None
                         else self.pool.for_clip(identity, int(shard["clip_seed"][n])))
            item["exemplars"] = torch.as_tensor(exemplars, dtype=torch.float32)
        return item


class OnTheFlyWindows(torch.utils.data.Dataset):
    """The same items as `WindowDataset`, generated when asked: procedural motion of the
    given identities, observed through the rig, no files. Item i is reproducible."""

    def __init__(self, identity_seeds: list[int], window: int, length: int, config: BenchmarkConfig) -> None:
        self.identity_seeds = identity_seeds
        self.window = window
        self.length = length
        self.config = config
        self._maker: ClipMaker | None = None

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        if self._maker is None:  # built in each worker process
            self._maker = ClipMaker(dataclasses.replace(self.config, mocap_fraction=0.0, render=False))
        seed = self.identity_seeds[i % len(self.identity_seeds)]
        clip = self._maker.make(seed, 10_000 + i, self.window, ("procedural",))
        item = {key: torch.as_tensor(np.asarray(clip[key])) for key in FIELDS[:4]}
        return {**item, **prior_tensors(self._maker.prior(seed))}
