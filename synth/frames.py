"""Rendered image sets that train and test the image front-ends.

Two kinds, each a folder of shards written like the benchmark's (one `.npy` per field,
memory-mappable, a shard appears atomically so an interrupted build resumes):

- **ego** (`build_ego_frames`): stereo frames of the head-mounted rig, a few per second
  of each identity's clips (BVH or procedural motion, a random room and light per clip).
      images (N, 2, S, S, 3) uint8 BGR   both views resized to S x S (`size`)
      uv (N, 2, 56, 2) float32          true keypoints in the rig's pixels
      in_view, occluded (N, 2, 56) bool
- **photo** (`build_photo_frames`): full-body third-person photos of each identity in
  many of its natural poses, as enrolment photos are taken (`synth.photos`).
      images (N, H, W, 3) uint8 BGR     the photo at `scale` of the camera's resolution
      uv (N, 56, 2) float32             true keypoints in the stored image's pixels
      in_view, occluded (N, 56) bool
      depth (N, H, W) float16           depth along the optical axis (m), 0 off the body
      mask (N, H, W) bool               pixels that see the body

`frames.json` beside the shards records what was built, from which config and code.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from body.provenance import code_version
from synth.dataset import BenchmarkConfig, ClipMaker
from synth.motion import Motion
from synth.shards import finished_shards, write_shard

EGO_FIELDS = ("images", "uv", "in_view", "occluded")
PHOTO_FIELDS = ("images", "uv", "in_view", "occluded", "depth", "mask")


@dataclass(frozen=True)
class EgoFrameSet:
    identities: int
    first_identity_seed: int
    clips_per_identity: int = 2
    frames_per_clip: int = 48
    stride: int = 6  # rendered frames are this many motion frames apart (0.2 s at 30 fps)
    size: int = 128  # stored image side (px)
    first_clip_seed: int = 500  # clips of their own, apart from the tracker's
    shard_jobs: int = 16


@dataclass(frozen=True)
class PhotoFrameSet:
    identities: int
    first_identity_seed: int
    photos_per_identity: int = 25
    scale: float = 0.5  # stored resolution relative to the photo camera's
    shard_identities: int = 8


def build_ego_frames(out: str | Path, frames: EgoFrameSet, config: BenchmarkConfig, progress: bool = True) -> Path:
    """Render (or finish rendering) an ego frame set under `out`."""
    maker = ClipMaker(config)
    jobs = [(s, frames.first_clip_seed + c) for s in range(frames.first_identity_seed,
                                                            frames.first_identity_seed + frames.identities)
            for c in range(frames.clips_per_identity)]

    def render(job):
        identity_seed, clip_seed = job
        motion, _ = maker.motion(identity_seed, clip_seed, frames.frames_per_clip * frames.stride, ("procedural", "mocap"))
        sampled = Motion(motion.rotations[:: frames.stride], motion.translation[:: frames.stride],
                         motion.fps / frames.stride)
        sim = maker.simulate(identity_seed, clip_seed, sampled, render=True)
        images = np.stack([_resize(sim.images[view], frames.size) for view in ("left", "right")], axis=1)
        obs = sim.observations
        return {"images": images, "uv": obs["uv"].astype(np.float32), "in_view": obs["in_view"],
                "occluded": obs["occluded"]}

    return _build(Path(out), "ego", asdict(frames), config, jobs, frames.shard_jobs, render, EGO_FIELDS, progress)


def build_photo_frames(out: str | Path, frames: PhotoFrameSet, config: BenchmarkConfig, progress: bool = True) -> Path:
    """Render (or finish rendering) a photo frame set under `out`."""
    from synth.identity import stream
    from synth.photos import PhotoConfig, axis_depth, photo_camera
    from synth.render import Appearance, BodySurface, Scene, render_view
    from synth.visibility import keypoint_occlusion

    maker = ClipMaker(config)
    surface = BodySurface.from_anny(maker.body)
    photo = PhotoConfig()
    seeds = list(range(frames.first_identity_seed, frames.first_identity_seed + frames.identities))

    def render(seed):
        identity = maker.identity(seed)
        poses = identity.exemplar_poses(maker.body, frames.photos_per_identity)
        with torch.no_grad():
            posed = maker.body(identity.shape_tensor(), torch.as_tensor(poses.rotations, dtype=torch.float32),
                               torch.as_tensor(poses.translation, dtype=torch.float32))
        appearance = Appearance.random(int(stream(seed, "appearance").integers(2**31)))
        rng = stream(seed, "photo-frames")
        items = {key: [] for key in PHOTO_FIELDS}
        for kp, verts in zip(posed.keypoints.double().numpy(), posed.vertices.double().numpy()):
            camera, pose = photo_camera(kp, rng, photo)
            scene = Scene.random(int(rng.integers(2**31)), centre=tuple(kp[:, :2].mean(axis=0)))
            view = render_view(camera, pose, verts, surface, appearance, scene)
            uv, _ = camera.project_world(kp, pose)
            in_view, occluded = keypoint_occlusion(camera, pose, kp, view.depth)
            size = (round(camera.width * frames.scale), round(camera.height * frames.scale))
            depth = np.where(view.body_mask, axis_depth(camera, view), 0.0).astype(np.float32)
            items["images"].append(cv2.resize(view.image[..., ::-1], size, interpolation=cv2.INTER_AREA))
            items["uv"].append(((uv + 0.5) * frames.scale - 0.5).astype(np.float32))
            items["in_view"].append(in_view)
            items["occluded"].append(occluded)
            items["depth"].append(cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST).astype(np.float16))
            items["mask"].append(cv2.resize(view.body_mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0)
        return {key: np.stack(value) for key, value in items.items()}

    return _build(Path(out), "photo", asdict(frames), config, seeds, frames.shard_identities, render, PHOTO_FIELDS,
                  progress)


def load_frames(root: str | Path) -> tuple[dict, list[dict[str, np.ndarray]]]:
    """(frames.json, shards): every shard's fields memory-mapped."""
    root = Path(root)
    meta_file = root / "frames.json"
    if not meta_file.is_file():
        raise FileNotFoundError(f"{root}: not a frame set (no frames.json); build it with `rewind synth frames`")
    meta = json.loads(meta_file.read_text())
    fields = EGO_FIELDS if meta["kind"] == "ego" else PHOTO_FIELDS
    shards = [{key: np.load(shard / f"{key}.npy", mmap_mode="r") for key in fields}
              for shard in finished_shards(root)]
    return meta, shards


def _build(out: Path, kind: str, frame_set: dict, config: BenchmarkConfig, jobs: list, per_shard: int, render,
           fields: tuple[str, ...], progress: bool) -> Path:
    from body.progress import progress_bar as tqdm

    out.mkdir(parents=True, exist_ok=True)
    shards = [jobs[a : a + per_shard] for a in range(0, len(jobs), per_shard)]
    bar = tqdm(total=len(jobs), desc=f"{kind} frames", unit="job", disable=not progress)
    for k, shard in enumerate(shards):
        final = out / f"shard-{k:05d}"
        if not final.exists():
            parts = []
            for job in shard:
                parts.append(render(job))
                bar.update(1)
            write_shard(final, ((key, np.concatenate([p[key] for p in parts])) for key in fields))
        else:
            bar.update(len(shard))
    bar.close()
    if kind == "ego":
        from body.cameras import save_rig
        from synth.rig import default_rig

        save_rig(default_rig(), out / "rig.json")
    count = sum(len(np.load(s / "uv.npy", mmap_mode="r")) for s in finished_shards(out))
    (out / "frames.json").write_text(json.dumps({"kind": kind, "frame_set": frame_set, "frames": count,
                                                 "benchmark": config.to_dict(), "code_version": code_version()},
                                                indent=1))
    return out


def _resize(images: np.ndarray, size: int) -> np.ndarray:
    """(T, H, W, 3) -> (T, size, size, 3), area-averaged."""
    if images.shape[1:3] == (size, size):
        return images
    return np.stack([cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA) for image in images])
