"""Synthetic stereo rendering speed: shaded stereo frames per second, and the depth-only
keypoint-visibility path, for the Anny body in a few random poses seen by the default
head-mounted rig of the synthetic world (`synth.rig`: two 256x256 OCam fisheyes of 190
degrees, following the head) in a seeded room.

Posing the body (the Anny forward pass, see benchmarks/body_forward.py) is not timed.

    python -m benchmarks.render_speed [--frames 60] [--poses 6] [--out benchmarks/results/render_speed.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from dataclasses import asdict
from pathlib import Path

import numba
import numpy as np
import roma
import torch

from body.models.anny_model import AnnyBody
from synth.render import Appearance, BodySurface, Scene, render_stereo
from synth.rig import RigConfig, default_rig, device_poses
from synth.visibility import stereo_keypoint_visibility

GOAL_STEREO_FPS = 10.0
VISIBILITY_SCALE = 0.5
# Bones that get a random rotation (rotation vector, normal with this std, radians).
POSED_BONES = ("upperarm01", "lowerarm01", "upperleg01", "lowerleg01", "spine02", "neck01")
POSE_STD_RAD = 0.35


def random_poses(model: AnnyBody, n: int, seed: int = 0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    rotvec = torch.zeros(n, model.num_joints, 3)
    for i, name in enumerate(model.joint_names):
        if name.split(".")[0] in POSED_BONES:
            rotvec[:, i] = POSE_STD_RAD * torch.randn(n, 3, generator=generator)
    return roma.rotvec_to_rotmat(rotvec)


def time_calls(fn, n: int) -> list[float]:
    times = []
    for i in range(n):
        start = time.perf_counter()
        fn(i)
        times.append((time.perf_counter() - start) * 1000)
    return times


def summary(times: list[float]) -> dict[str, float]:
    median = statistics.median(times)
    return {"median_ms": round(median, 3), "p90_ms": round(sorted(times)[int(0.9 * len(times))], 3),
            "min_ms": round(min(times), 3), "stereo_frames_per_s": round(1000.0 / median, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--poses", type=int, default=6)
    parser.add_argument("--out", default="benchmarks/results/render_speed.json")
    args = parser.parse_args()

    model = AnnyBody()
    surface = BodySurface.from_anny(model)
    with torch.no_grad():
        out = model(model.default_shape(), random_poses(model, args.poses))
    vertices = out.vertices.double().numpy()
    keypoints = out.keypoints.double().numpy()
    config = RigConfig()
    rig = default_rig(config)
    poses = rig.camera_poses(device_poses(out.head_pose.double().numpy(), config))  # (P, 2, 4, 4)
    looks = [(Appearance.random(i), Scene.random(i)) for i in range(args.poses)]

    def render(i: int) -> None:
        p = i % args.poses
        render_stereo(rig, poses[p], vertices[p], surface, *looks[p])

    def visibility(i: int) -> None:
        p = i % args.poses
        stereo_keypoint_visibility(rig, poses[p], keypoints[p], vertices[p], surface.faces, VISIBILITY_SCALE)

    for p in range(args.poses):  # compile / load the kernels, build the textures
        render(p)
        visibility(p)
    results = {"render_stereo": summary(time_calls(render, args.frames)),
               "visibility_stereo": summary(time_calls(visibility, args.frames))}
    visible = stereo_keypoint_visibility(rig, poses, keypoints, vertices, surface.faces, VISIBILITY_SCALE)
    for key, r in results.items():
        print(f"{key:18s} median {r['median_ms']:7.2f} ms   p90 {r['p90_ms']:7.2f} ms   "
              f"{r['stereo_frames_per_s']:6.1f} stereo frames/s")
    print(f"visible keypoints per view: {visible.mean():.2f}")

    report = {
        "benchmark": "synth_render_speed",
        "command": f"python -m benchmarks.render_speed --frames {args.frames} --poses {args.poses}",
        "frames": args.frames,
        "poses": args.poses,
        "rig": {"camera": "ocam", **asdict(config)},
        "mesh": {"body_triangles": len(surface.faces), "room_triangles": [len(s.faces) for _, s in looks]},
        "visibility_depth_scale": VISIBILITY_SCALE,
        "goal_stereo_frames_per_s": GOAL_STEREO_FPS,
        "results": results,
        "visible_keypoint_fraction": round(float(visible.mean()), 3),
        "machine": {
            "cpu_count": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
            "torch": torch.__version__,
            "numpy": np.__version__,
            "numba": numba.__version__,
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
        },
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
