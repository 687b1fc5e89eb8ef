"""Anny 56-keypoint forward pass: milliseconds per call at batch 64, joints-only and
full-mesh paths, with one shape shared by the batch and with a shape per sample.

    python -m benchmarks.body_forward [--batch 64] [--repeats 30] [--out benchmarks/results/body_forward.json]
"""

from __future__ import annotations

import argparse
import statistics

import roma
import torch

from benchmarks import time_calls, write_report
from body.models.anny_model import AnnyBody

GOAL_JOINTS_MS = 30.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--out", default="benchmarks/results/body_forward.json")
    args = parser.parse_args()

    torch.manual_seed(0)
    model = AnnyBody()
    b = args.batch
    pose = roma.rotvec_to_rotmat(0.3 * torch.randn(b, model.num_joints, 3))
    shapes = {"shared_shape": model.default_shape(), "shape_per_sample": torch.rand(b, len(model.shape_names))}
    results = {}
    with torch.inference_mode():
        for shape_case, shape in shapes.items():
            for path, with_vertices in (("joints_only", False), ("full_mesh", True)):
                times = time_calls(lambda _: model(shape, pose, with_vertices=with_vertices), args.repeats, warmup=3)
                key = f"{path}/{shape_case}"
                results[key] = {
                    "median_ms": round(statistics.median(times), 3),
                    "p90_ms": round(sorted(times)[int(0.9 * len(times))], 3),
                    "min_ms": round(min(times), 3),
                }
                print(f"{key:30s} median {results[key]['median_ms']:8.2f} ms   p90 {results[key]['p90_ms']:8.2f} ms")

    report = {
        "benchmark": "anny_keypoints_forward",
        "command": "python -m benchmarks.body_forward " + f"--batch {b} --repeats {args.repeats}",
        "batch": b,
        "repeats": args.repeats,
        "goal_joints_only_ms": GOAL_JOINTS_MS,
        "results": results,
    }
    write_report(args.out, report)


if __name__ == "__main__":
    main()
