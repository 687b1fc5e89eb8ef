"""Real motion files in: does every dialect import, are the retargeted limbs where the
source's are, and how fast are import, retargeting and grounding.

Sources (each where present under REWIND_DATA, default ../shared/data): CMU's two BVH
dialects (`mocap/cmu_bvh_headers`), CMU's ASF/AMC (`mocap/cmu_asf_amc`), and a seeded
sample of Bandai Namco 1 and 2. Each file is performed as captured (`--style none`) by
identity 0, and the limb directions (the 8 segments of upper arms, forearms, thighs and
shins) are compared with the source's, beside two references in the same table: the
identity's style laid over the motion (the default of `rewind synth clip`), and the rest
pose, which ignores the motion. Speed is output frames (30 fps) per second, from reading
the file to the grounded motion, style included or not, on `--threads` torch threads
(default 1: the work is many small tensor operations, which a second thread slows down
whenever the other core is busy; a dataset build scales by running processes).

    python -m benchmarks.motion_import [--per-dataset 12] [--threads 1] [--out benchmarks/results/motion_import.json]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from benchmarks import write_report
from body.models.anny_model import AnnyBody
from synth.dataset import data_root
from synth.grounding import pose_sequence
from synth.identity import SyntheticIdentity
from synth.joint_map import map_skeleton
from synth.mocap import read_motion
from synth.motion import Motion
from synth.motion_library import MotionFolder, motion_files
from synth.retarget import file_motion, limb_direction_error

GOAL_FRAMES_PER_S = 1000.0


def sources(per_dataset: int, seed: int = 0) -> dict[str, list[tuple]]:
    """Dataset name -> [(motion path, asf path or None)]: all CMU files, a seeded sample of
    each Bandai Namco dataset."""
    root, rng, out = data_root(), np.random.default_rng(seed), {}
    for name in ("cmu_bvh_headers", "cmu_asf_amc", "bandai_namco_1", "bandai_namco_2"):
        files = motion_files(MotionFolder(f"mocap/{name}"), root)
        if name.startswith("bandai") and len(files) > per_dataset:
            files = [files[i] for i in sorted(rng.choice(len(files), per_dataset, replace=False))]
        if files:
            out[name] = [(f.path, f.asf) for f in files]
    return out


def measure(body: AnnyBody, identity: SyntheticIdentity, path, asf) -> dict:
    source = read_motion(path, asf)
    joint_map = map_skeleton(source.names, source.parents)
    row = {"file": path.name, "scheme": joint_map.scheme, "unit": source.unit}
    for style, key in ((False, "none"), (True, "identity")):
        start = time.perf_counter()
        motion = file_motion(body, identity, None, 0, path, asf, style=style)
        row[f"seconds_{key}"] = time.perf_counter() - start
        row[f"frames_{key}"] = len(motion)
        keypoints, soles = pose_sequence(body, identity.shape_tensor(), motion, with_soles=True)
        n = min(len(keypoints), len(source.rotations))
        row[f"limb_error_deg_{key}"] = limb_direction_error(source, joint_map, keypoints[:n])
        if not style:
            row["lowest_sole_m"] = float(soles.min())
            row["median_lower_sole_m"] = float(np.median(soles.min(axis=1)))
    rest = Motion(np.tile(np.eye(3), (len(source.rotations), len(body.joint_names), 1, 1)),
                  np.zeros((len(source.rotations), 3)), source.fps)
    row["limb_error_deg_rest_pose"] = limb_direction_error(
        source, joint_map, pose_sequence(body, identity.shape_tensor(), rest))
    return row


def summarise(rows: list[dict]) -> dict:
    def fps(key):
        return sum(r[f"frames_{key}"] for r in rows) / sum(r[f"seconds_{key}"] for r in rows)

    return {
        "files": len(rows),
        "frames": sum(r["frames_none"] for r in rows),
        "limb_error_deg": {k: round(float(np.mean([r[f"limb_error_deg_{k}"] for r in rows])), 2)
                           for k in ("none", "identity", "rest_pose")},
        "worst_limb_error_deg_none": round(max(r["limb_error_deg_none"] for r in rows), 2),
        "lowest_sole_m": round(min(r["lowest_sole_m"] for r in rows), 4),
        "frames_per_s": {"none": round(fps("none"), 1), "identity": round(fps("identity"), 1)},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--per-dataset", type=int, default=12, help="Bandai Namco files sampled per dataset")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--out", default="benchmarks/results/motion_import.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    body = AnnyBody()
    identity = SyntheticIdentity.from_seed(0, body)
    found = sources(args.per_dataset)
    if not found:
        raise SystemExit(f"no motion data under {data_root()} (set REWIND_DATA)")
    first = next(iter(found.values()))[0]
    file_motion(body, identity, None, 0, *first)  # warm-up: caches of the body model
    results = {}
    for name, files in found.items():
        rows = [measure(body, identity, path, asf) for path, asf in files]
        results[name] = {"summary": summarise(rows), "files": rows}
        s = results[name]["summary"]
        print(f"{name:16s} {s['files']:3d} files {s['frames']:6d} frames  limb error (deg): as captured "
              f"{s['limb_error_deg']['none']:5.2f}, with style {s['limb_error_deg']['identity']:5.2f}, rest pose "
              f"{s['limb_error_deg']['rest_pose']:5.2f}   frames/s: as captured {s['frames_per_s']['none']:6.0f}, "
              f"with style {s['frames_per_s']['identity']:6.0f}")
    everything = [r for v in results.values() for r in v["files"]]
    overall = summarise(everything)
    print(f"all: {overall['frames_per_s']['identity']:.0f} output frames/s with style (goal {GOAL_FRAMES_PER_S:.0f})")
    write_report(args.out, {
        "benchmark": "motion_import",
        "command": f"python -m benchmarks.motion_import --per-dataset {args.per_dataset} --threads {args.threads}",
        "identity_seed": 0,
        "goal_frames_per_s": GOAL_FRAMES_PER_S,
        "overall": overall,
        "datasets": results,
    })


if __name__ == "__main__":
    main()
