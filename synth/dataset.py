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
        identity_seed, clip_seed (N,), source (N,) "procedural" | motion file name
        style, content (N,)           the motion file's labels ("" for procedural clips)

A shard appears atomically (written aside, then renamed), so an interrupted build
resumes where it stopped. `OnTheFlyWindows` makes the same items without any files.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from body.cameras import save_rig
from body.identity import IdentityPrior
from body.provenance import code_version
from synth.motion_library import MotionFile, MotionFolder, motion_files, share_of
from synth.observations import DetectorNoise
from synth.rig import PoseNoise, default_rig

if TYPE_CHECKING:
    from synth.motion import Motion
    from synth.simulate import SimulatedClip

FIELDS = ("keypoints", "camera_poses", "detections", "visible", "identity_seed", "clip_seed", "source", "style",
          "content")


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
                **data,
            )
        except (TypeError, KeyError, AttributeError) as e:
            raise ValueError(f"not a benchmark config ({e})") from None

    def __post_init__(self) -> None:
        unknown = {n: s.motion_share for n, s in self.splits.items()
                   if s.motion_share is not None and s.motion_share not in self.motion_shares}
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
        self._shares = {name: [f for f in self.motion_files if share_of(f, config.motion_shares) == name]
                        for name in config.motion_shares}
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

    def motion(self, identity_seed: int, clip_seed: int, frames: int, sources: tuple[str, ...],
               share: str | None = None) -> tuple[Motion, MotionFile | None]:
        """The clip's motion performed by the identity, and the motion file it came from
        (None: the procedural source); files from the motion `share` only, when given."""
        from synth.retarget import file_motion

        identity = self.identity(identity_seed)
        rng = np.random.default_rng([identity_seed, 7, clip_seed])
        files = self.motion_files if share is None else self._shares[share]
        if "mocap" in sources and files and rng.random() < self.config.mocap_fraction:
            file = files[rng.integers(len(files))]
            candidate = file_motion(self.body, identity, None, clip_seed, file.path, file.asf)
            if len(candidate) >= frames:
                start = int(rng.integers(len(candidate) - frames + 1))
                return candidate.window(start, start + frames), file
        return identity.natural_motion(self.body, frames / self.config.fps, clip_seed), None

    def simulate(self, identity_seed: int, clip_seed: int, motion: Motion, render: bool) -> SimulatedClip:
        from synth.simulate import SimulationConfig, simulate

        return simulate(
            self.body, self.identity(identity_seed), motion, clip_seed,
            SimulationConfig(pose_noise=self.config.pose_noise, detector=self.config.detector),
            rig=self.rig, render=render, prior=self.prior(identity_seed),
        )

    def make(self, identity_seed: int, clip_seed: int, frames: int, sources: tuple[str, ...],
             share: str | None = None) -> dict[str, Any]:
        motion, file = self.motion(identity_seed, clip_seed, frames, sources, share)
        sim = self.simulate(identity_seed, clip_seed, motion, self.config.render)
        return {
            "keypoints": sim.keypoints.astype(np.float32),
            "camera_poses": sim.camera_poses.astype(np.float32),
            "detections": sim.observations["detections"].astype(np.float32),
            "visible": sim.observations["visible"],
            "identity_seed": identity_seed,
            "clip_seed": clip_seed,
            "source": file.path.name if file else "procedural",
            "style": file.style if file else "",
            "content": file.content if file else "",
        }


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
        summary["splits"][name] = {"clips": len(jobs), "frames_per_clip": split.clip_frames, "shards": len(shards)}
    sources = {name: split_sources(out, name) for name in summary["splits"]}
    for name, used in sources.items():
        summary["splits"][name].update(source_shares(used, sources.get("train") if name != "train" else None))
    (out / "dataset.json").write_text(json.dumps(summary, indent=1))
    return out


def split_sources(root: Path, split: str) -> np.ndarray:
    """(N,) the source of every clip of a split on disk: "procedural" or a motion file name."""
    shards = sorted(p for p in (root / split).glob("shard-[0-9]*") if not p.name.endswith(".partial"))
    return np.concatenate([np.load(p / "source.npy") for p in shards]) if shards else np.array([], dtype=str)


def source_shares(sources: np.ndarray, train: np.ndarray | None) -> dict[str, float]:
    """The share of a split's clips (and so frames: a split's clips are of one length) that
    are motion capture and procedural, and, beside a training split, the share of its
    clips that perform a motion file some training clip performs too."""
    mocap = sources != "procedural"
    out = {"mocap_share": round(float(mocap.mean()), 4) if len(sources) else 0.0,
           "procedural_share": round(float((~mocap).mean()), 4) if len(sources) else 0.0}
    if train is not None:
        seen = set(train[train != "procedural"].tolist())
        out["shares_motion_file_with_train"] = round(float(np.isin(sources, list(seen)).mean()), 4) if len(sources) else 0.0
    return out


def _write_shard(final: Path, clips: list[dict[str, Any]]) -> None:
    tmp = final.with_name(final.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    for key in FIELDS:
        np.save(tmp / f"{key}.npy", np.stack([np.asarray(c[key]) for c in clips]))
    tmp.rename(final)


# -- torch datasets ---------------------------------------------------------------------


def prior_tensors(prior: IdentityPrior) -> dict[str, torch.Tensor]:
    """The four identity priors a tracker may be conditioned on."""
    return {
        "height": torch.tensor([prior.height_m], dtype=torch.float32),
        "shape": torch.tensor(prior.shape, dtype=torch.float32),
        "bone_lengths": torch.as_tensor(prior.bone_lengths, dtype=torch.float32),
        "exemplars": torch.as_tensor(prior.exemplars, dtype=torch.float32),
    }


class WindowDataset(torch.utils.data.Dataset):
    """T-frame windows of a split on disk, with their identity's priors.

    Items: keypoints (T, 56, 3), camera_poses (T, 2, 4, 4), detections (T, 2, 56, 3),
    visible (T, 2, 56), height (1,), shape (6,), bone_lengths (52,), exemplars (10, 56, 3).
    """

    def __init__(self, root: str | Path, split: str, window: int, stride: int | None = None) -> None:
        folder = Path(root) / split
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such split; build it with `rewind synth dataset`")
        self.shards = [
            {key: np.load(shard / f"{key}.npy", mmap_mode="r") for key in FIELDS}
            for shard in sorted(folder.glob("shard-[0-9]*"))
            if not shard.name.endswith(".partial")
        ]
        priors = json.loads((folder / "identities.json").read_text())
        self.priors = {int(s): prior_tensors(IdentityPrior.from_dict(p)) for s, p in priors.items()}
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
        item = {key: torch.as_tensor(np.array(shard[key][n, window])) for key in FIELDS[:4]}
        return {**item, **self.priors[int(shard["identity_seed"][n])]}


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
