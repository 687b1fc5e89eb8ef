"""Trains the 2D-to-3D lifter (`enroll.lifter`) on the body keypoints of a benchmark
built by `rewind synth dataset` (for the shipped lifter, the real-motion benchmark: Bandai
Namco motion capture retargeted onto Anny identities, with a share of procedural motion),
seen by random cameras:

    python -m enroll.lifter_train --data data/real-motion

Each training pose is mirrored at random, bent at the hips (the upper body forward, or
both legs, as in sitting on the floor), its arms and legs turned about the shoulder or
hip, and the whole body tilted, each at random (poses the capture lacks), and seen from
any heading, from below the hips to well above the head, at 1.8 to 7 m, with a little
roll; its 2D keypoints get noise, outliers and missing keypoints. The best validation
weights (PA-MPJPE on the val split's poses under fixed random views, beside that of the
training poses' mean pose, which ignores the input) are written with the command, data
and code version that made them.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import roma
import torch

from body import skeleton
from body.geometry import procrustes_align
from enroll.lifter import BODY, LIFTER_FILE, Lifter, LifterConfig, normalise, to_camera

MIRROR = [skeleton.MIRROR[k] for k in BODY]
# the limbs turned by the pose augmentation: (proximal joint, the keypoints it moves)
LIMBS = [(skeleton.INDEX[f"{s}_{root}"], [skeleton.INDEX[f"{s}_{k}"] for k in rest])
         for s in ("left", "right") for root, *rest in (("shoulder", "elbow", "wrist"),
                                                        ("hip", "knee", "ankle", "toe"))]
LIMB_SHARE = 0.3  # of the limbs, turned
LIMB_ANGLE_RAD = 1.2  # at most
# bent at the hips (the upper body forward, as in a deep bend, or both legs, as in sitting
# on the floor) and the whole body tilted (lying, crawling): poses the capture lacks
UPPER = [skeleton.INDEX[n] for n in ("head", "neck")] + [
    skeleton.INDEX[f"{s}_{p}"] for s in ("left", "right") for p in ("shoulder", "elbow", "wrist")]
LEGS = [skeleton.INDEX[f"{s}_{p}"] for s in ("left", "right") for p in ("knee", "ankle", "toe")]
FLEX_SHARE, FLEX_RAD = 0.3, (-0.3, 1.7)
TILT_SHARE, TILT_RAD = 0.15, 1.6
ELEVATION_RAD = (-0.35, 0.9)  # the camera's angle above the body's centre
DISTANCE_M = (1.8, 7.0)
ROLL_STD_RAD = 0.08
NOISE_SHARE = 0.04  # 2D noise std, at most, as a share of the keypoints' spread
OUTLIER_SHARE, OUTLIER_SIZE = 0.03, 0.3
MISSING_SHARE, TOE_MISSING_SHARE = 0.08, 0.5  # many sidecars carry no toes


def load_poses(root: Path, split: str, frame_step: int) -> torch.Tensor:
    """(N, 16, 3) world body keypoints of every `frame_step`-th frame of a split."""
    shards = sorted((root / split).glob("shard-*"))
    if not shards:
        raise FileNotFoundError(f"{root}: no {split} split; build it with `rewind synth dataset`")
    poses = [np.load(s / "keypoints.npy", mmap_mode="r")[:, ::frame_step, BODY].reshape(-1, len(BODY), 3)
             for s in shards]
    return torch.as_tensor(np.concatenate(poses), dtype=torch.float32)


def _turned(poses: torch.Tensor, moved: list[int], pivot: torch.Tensor, rotvec: torch.Tensor) -> torch.Tensor:
    """poses (B, 16, 3) with the keypoints `moved` turned by the rotation vectors (B, 3)
    about the points `pivot` (B, 1, 3)."""
    rotation = roma.rotvec_to_rotmat(rotvec)
    poses = poses.clone()
    poses[:, moved] = (poses[:, moved] - pivot) @ rotation.transpose(-1, -2) + pivot
    return poses


def augment(poses: torch.Tensor, g: torch.Generator) -> torch.Tensor:
    """(B, 16, 3) world poses -> mirrored, bent at the hips, limbs turned and tilted as
    a whole, each at random."""
    b = len(poses)
    share = lambda p: (torch.rand(b, 1, generator=g) < p).float()
    mirrored = poses[:, MIRROR] * torch.tensor([-1.0, 1.0, 1.0])
    poses = torch.where(share(0.5)[..., None] > 0, mirrored, poses)
    # about the hips' axis: a positive angle takes the head forward (the facing is
    # lateral x up) and, with the opposite sign, the knees forward
    left, right = poses[:, skeleton.INDEX["left_hip"]], poses[:, skeleton.INDEX["right_hip"]]
    lateral = torch.nn.functional.normalize(left - right, dim=-1)
    angle = (FLEX_RAD[0] + (FLEX_RAD[1] - FLEX_RAD[0]) * torch.rand(b, 1, generator=g)) * share(FLEX_SHARE)
    upper = share(0.5)
    hips = (left + right)[:, None] / 2
    poses = _turned(poses, UPPER, hips, lateral * angle * upper)
    poses = _turned(poses, LEGS, hips, -lateral * angle * (1 - upper))
    for root, moved in LIMBS:
        axis = torch.nn.functional.normalize(torch.randn(b, 3, generator=g), dim=-1)
        angle = torch.rand(b, 1, generator=g) * LIMB_ANGLE_RAD * share(LIMB_SHARE)
        poses = _turned(poses, moved, poses[:, root:root + 1], axis * angle)
    heading = torch.rand(b, generator=g) * 2 * math.pi
    horizontal = torch.stack([torch.cos(heading), torch.sin(heading), torch.zeros_like(heading)], -1)
    tilt = torch.rand(b, 1, generator=g) * TILT_RAD * share(TILT_SHARE)
    return _turned(poses, list(range(len(BODY))), poses.mean(1, keepdim=True), horizontal * tilt)


def random_views(poses: torch.Tensor, g: torch.Generator) -> torch.Tensor:
    """(B, 16, 3) world poses (Z up) -> (B, 16, 3) in the axes of a random camera (x right,
    y down, z forward) looking at each pose's centre."""
    b = len(poses)
    u = lambda lo, hi: lo + (hi - lo) * torch.rand(b, generator=g)
    centre = poses.mean(1)
    yaw = u(0.0, 2 * math.pi)
    elevation, distance = u(*ELEVATION_RAD), u(*DISTANCE_M)
    back = torch.stack([torch.cos(elevation) * torch.cos(yaw), torch.cos(elevation) * torch.sin(yaw),
                        torch.sin(elevation)], -1)
    forward = -back
    right = torch.nn.functional.normalize(torch.linalg.cross(forward, torch.tensor([0.0, 0.0, 1.0]).expand_as(forward)),
                                          dim=-1)
    down = torch.linalg.cross(forward, right)
    world_to_camera = torch.stack([right, down, forward], -2)
    roll = roma.rotvec_to_rotmat(torch.tensor([0.0, 0.0, 1.0]) * (torch.randn(b, 1, generator=g) * ROLL_STD_RAD))
    rotation = roll @ world_to_camera
    eye = centre + distance[:, None] * back
    return (poses - eye[:, None]) @ rotation.transpose(-1, -2)


def observe(camera: torch.Tensor, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 16, 3) camera-frame poses -> their noisy rays (B, 16, 2) and presence (B, 16)."""
    b, k = camera.shape[:2]
    rays = camera[..., :2] / camera[..., 2:]
    spread = (rays - rays.mean(1, keepdim=True)).square().sum(-1).mean(1).sqrt()
    noise = torch.randn(b, k, 2, generator=g) * (torch.rand(b, 1, 1, generator=g) * NOISE_SHARE)
    outlier = (torch.rand(b, k, 1, generator=g) < OUTLIER_SHARE) * torch.randn(b, k, 2, generator=g) * OUTLIER_SIZE
    rays = rays + (noise + outlier) * spread[:, None, None]
    missing = torch.full((k,), MISSING_SHARE)
    missing[[skeleton.INDEX["left_toe"], skeleton.INDEX["right_toe"]]] = TOE_MISSING_SHARE
    present = torch.rand(b, k, generator=g) >= missing
    return rays, present


def target(camera: torch.Tensor, rotation: torch.Tensor, spread: torch.Tensor) -> torch.Tensor:
    """(B, 16, 3) camera-frame poses -> what the lifter should output (`enroll.lifter`)."""
    virtual = camera @ rotation
    centred = virtual - virtual.mean(1, keepdim=True)
    return centred / (virtual[..., 2].mean(1) * spread)[:, None, None]


def pa_mpjpe_mm(lifter: Lifter, camera: torch.Tensor, rays: torch.Tensor, present: torch.Tensor) -> float:
    inputs, rotation, spread = normalise(rays, present)
    with torch.no_grad():
        pred = to_camera(lifter(inputs, present), rotation, spread)
    return float((procrustes_align(pred.double(), camera.double()) - camera).norm(dim=-1).mean() * 1000)


def mean_pose_pa_mpjpe_mm(poses: torch.Tensor, camera: torch.Tensor) -> float:
    """The baseline that ignores the 2D input: the training poses' mean (heading removed),
    aligned onto each camera-frame pose (B, 16, 3) by the best similarity."""
    from body.identity import canonicalize

    mean = canonicalize(poses).mean(0).expand_as(camera)
    return float((procrustes_align(mean.double(), camera.double()) - camera).norm(dim=-1).mean() * 1000)


def train(data: Path, steps: int, batch_size: int, lr: float, frame_step: int, seed: int, out: Path,
          config: LifterConfig, command: str, validate_every: int = 1000, progress: bool = True) -> dict:
    """Trains a lifter, writing its best validation weights to `out`; -> the best
    validation PA-MPJPE, that of the mean pose (which ignores the input) and the curve
    (step 0: the untrained lifter)."""
    from body.progress import progress_bar
    from body.provenance import code_version

    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    poses = load_poses(data, "train", frame_step)
    val_g = torch.Generator().manual_seed(10_000 + seed)
    val_poses = load_poses(data, "val", 8)
    val_camera = random_views(val_poses, val_g)
    val_rays, val_present = observe(val_camera, val_g)
    baseline = round(mean_pose_pa_mpjpe_mm(poses, val_camera), 2)
    lifter = Lifter(config)
    optimiser = torch.optim.AdamW(lifter.parameters(), lr=lr, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, lr, total_steps=steps, pct_start=0.05)
    best = math.inf
    curve = [{"step": 0, "val_pa_mpjpe_mm": round(pa_mpjpe_mm(lifter.eval(), val_camera, val_rays, val_present), 2)}]
    for step in progress_bar(range(1, steps + 1), desc="lifter", disable=not progress):
        lifter.train()
        batch = augment(poses[torch.randint(len(poses), (batch_size,), generator=g)], g)
        camera = random_views(batch, g)
        rays, present = observe(camera, g)
        inputs, rotation, spread = normalise(rays, present)
        loss = (lifter(inputs, present) - target(camera, rotation, spread)).norm(dim=-1).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        if step % validate_every == 0 or step == steps:
            lifter.eval()
            val = pa_mpjpe_mm(lifter, val_camera, val_rays, val_present)
            curve.append({"step": step, "loss": round(loss.item(), 4), "val_pa_mpjpe_mm": round(val, 2)})
            if val < best:
                best = val
                meta = {"command": command, "code_version": code_version(), "data": str(data),
                        "train_poses": len(poses), "val_poses": len(val_poses), "step": step,
                        "val_pa_mpjpe_mm": round(val, 2), "val_mean_pose_pa_mpjpe_mm": baseline, "curve": curve,
                        "licence": "learnt from the Bandai Namco Research Motiondataset (CC BY-NC 4.0): "
                                   "non-commercial use only"}
                out.parent.mkdir(parents=True, exist_ok=True)
                lifter.save(out, meta)
    return {"best_val_pa_mpjpe_mm": round(best, 2), "val_mean_pose_pa_mpjpe_mm": baseline, "curve": curve}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default="data/real-motion", help="a benchmark from `rewind synth dataset`")
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--frame-step", type=int, default=2, help="use every N-th frame of the training clips")
    p.add_argument("--width", type=int, default=LifterConfig.width)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(LIFTER_FILE))
    args = p.parse_args(argv)
    command = (f"python -m enroll.lifter_train --data {args.data} --steps {args.steps} --batch-size {args.batch_size} "
               f"--lr {args.lr} --frame-step {args.frame_step} --width {args.width} --seed {args.seed}")
    result = train(Path(args.data), args.steps, args.batch_size, args.lr, args.frame_step, args.seed, Path(args.out),
                   LifterConfig(width=args.width), command)
    print(json.dumps({"out": args.out, **result}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
