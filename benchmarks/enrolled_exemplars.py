"""+ Exemplar as enrolment makes it: each clip's 10 fixed exemplar poses (from reserved
clips of its identity, never the tracked clip: `synth.dataset.ExemplarPool`) rendered as
photos with keypoint and depth sidecars (3 px noise, as `rewind synth photos --sidecars`)
and enrolled by the real pipeline (`enroll.enrol`) at the identity's height.

Writes, per clip, `DIR/{split}/enrolled/{identity}-{clip}.npy`: the profile's exemplars
(N <= 10, 56, 3), canonical, which `rewind benchmark table1` tracks the clip with for its
"+ Exemplar (enrolled)" row; and `DIR/{split}/enrolled.json`: per clip, the PA-MPJPE of
the enrolled exemplars against the poses photographed (all 56 keypoints and the 16 body
ones, these also per exemplar), the seconds and the mean 2D residual, beside the rest
pose's PA-MPJPE (a profile that ignores the photos). Finished clips are skipped, so an interrupted run resumes.

`--set` changes one FitConfig value to try it, and `--name` writes that trial beside the
real results (`DIR/{split}/NAME/`, `NAME.json`) instead of over them: on the validation
split, which the benchmark's tables never read.

    python -m benchmarks.enrolled_exemplars --data data/real-motion [--split test] [--max-clips N]
        [--set NAME=VALUE --name enrolled-TRIAL]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from benchmarks import SET_HELP, fit_overrides
from body.geometry import procrustes_align
from body.identity import canonicalize
from enroll.enrol import enrol
from enroll.fit import FitConfig
from synth.dataset import BenchmarkConfig, ClipMaker, ExemplarPool, split_shards

NOISE_PX = 3.0
MM = 1000.0
FAILED_MM = 100.0  # an exemplar this far from its pose (PA body) is another pose
ENROLLED = "enrolled"


def pa_each_mm(poses: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(N,) PA-MPJPE of each pose (N, K, 3) against its truth, mm."""
    p, t = torch.as_tensor(poses, dtype=torch.float64), torch.as_tensor(truth, dtype=torch.float64)
    return ((procrustes_align(p, t) - t).norm(dim=-1).mean(-1) * MM).numpy()


def _pa_mm(poses: np.ndarray, truth: np.ndarray) -> float:
    return float(pa_each_mm(poses, truth).mean())


def split_clip_keys(folder: Path) -> list[tuple[int, int]]:
    """(identity seed, clip seed) of every clip of a split on disk, in order."""
    keys = []
    for shard in split_shards(folder.parent, folder.name):
        keys += list(zip(np.load(shard / "identity_seed.npy").tolist(), np.load(shard / "clip_seed.npy").tolist()))
    return keys


def enrol_clip(maker: ClipMaker, pool: ExemplarPool, split_name: str, identity: int, clip: int,
               config: FitConfig = FitConfig()) -> tuple[np.ndarray, dict]:
    """The enrolled exemplars of one clip, and how they compare with the poses photographed."""
    from synth.photos import read_photo_truth, write_photos

    split = maker.config.splits[split_name]
    rows = pool.clip_indices(identity, clip)
    truth = pool.poses[pool.row[identity], rows]
    person = maker.identity(identity)
    with tempfile.TemporaryDirectory() as tmp:
        write_photos(maker.body, person, tmp, sidecars=True, noise_px=NOISE_PX,
                     poses=maker.pool_poses(identity, split, rows))
        shown_poses = read_photo_truth(tmp).exemplars
        if not np.allclose(shown_poses, truth, atol=1e-4):
            raise RuntimeError(f"clip {identity}-{clip}: the photos do not show the pool's poses (a changed dataset?)")
        start = time.perf_counter()
        enrolment = enrol(Path(tmp), person.height_m, maker.body, config=config, progress=False, keypoints="sidecars")
        seconds = time.perf_counter() - start
    shown = [int(name.split("-")[1].split(".")[0]) for name in enrolment.summary["exemplar_photos"]]
    exemplars = enrolment.identity.exemplars.astype(np.float32)
    rest = canonicalize(maker.body.rest_keypoints(person.shape_tensor())[0].double().numpy())
    return exemplars, {
        "identity_seed": identity, "clip_seed": clip, "exemplars": len(exemplars),
        "pa_mpjpe_mm": round(_pa_mm(exemplars, truth[shown]), 2),
        "pa_mpjpe_body_mm": round(_pa_mm(exemplars[:, :16], truth[shown][:, :16]), 2),
        # per exemplar: enrolment's failures are whole poses, not a spread over all of them
        "pa_mpjpe_body_mm_each": pa_each_mm(exemplars[:, :16], truth[shown][:, :16]).round(1).tolist(),
        "rest_pose_pa_mpjpe_body_mm": round(_pa_mm(np.repeat(rest[None, :16], len(truth), 0), truth[:, :16]), 2),
        "mean_residual_px": enrolment.summary["mean_residual_px"], "seconds": round(seconds, 2),
    }


def main(argv: list[str] | None = None) -> int:
    from body.progress import progress_bar

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default="data/real-motion", metavar="DIR", help="a dataset with exemplar pools")
    p.add_argument("--split", default="test")
    p.add_argument("--max-clips", type=int, metavar="N", help="only the first N clips")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--name", default=ENROLLED, help=f"results folder and report name (default {ENROLLED}, "
                                                    "which the tables read; give a trial its own)")
    args = p.parse_args(argv)
    if args.set and args.name == ENROLLED:
        p.error(f"--set is a trial: give it its own --name, not {ENROLLED}, which the tables read")
    fit_config = replace(FitConfig(), **fit_overrides(args.set))
    root = Path(args.data)
    folder = root / args.split
    config = BenchmarkConfig.from_dict(json.loads((root / "dataset.json").read_text())["config"])
    identities = [int(s) for s in json.loads((folder / "identities.json").read_text())]
    pool = ExemplarPool.load(folder, identities)
    if pool is None:
        raise SystemExit(f"{folder}: no {ExemplarPool.FILE}; the dataset's config needs exemplar_clips")
    maker = ClipMaker(config)
    out = folder / args.name
    out.mkdir(exist_ok=True)
    report_path = folder / f"{args.name}.json"
    report = json.loads(report_path.read_text()) if report_path.exists() else {"clips": {}}
    keys = split_clip_keys(folder)[: args.max_clips]
    for identity, clip in progress_bar(keys, desc=f"enrol {args.split}", unit="clip"):
        name = f"{identity}-{clip}"
        if (out / f"{name}.npy").exists() and name in report["clips"]:
            continue
        exemplars, row = enrol_clip(maker, pool, args.split, identity, clip, fit_config)
        np.save(out / f"{name}.partial.npy", exemplars)
        (out / f"{name}.partial.npy").rename(out / f"{name}.npy")
        report["clips"][name] = row
        rows = list(report["clips"].values())
        report["mean"] = {k: round(float(np.mean([r[k] for r in rows])), 2) for k in
                          ("pa_mpjpe_mm", "pa_mpjpe_body_mm", "rest_pose_pa_mpjpe_body_mm", "seconds")}
        each = np.concatenate([r["pa_mpjpe_body_mm_each"] for r in rows if "pa_mpjpe_body_mm_each" in r] or [[]])
        if len(each):
            report["mean"][f"share_of_exemplars_over_{FAILED_MM:.0f}mm_body"] = round(float((each > FAILED_MM).mean()), 3)
        report["command"] = " ".join(["python -m benchmarks.enrolled_exemplars", "--data", args.data, "--split", args.split]
                                     + (["--max-clips", str(args.max_clips)] if args.max_clips else [])
                                     + [f"--set {pair}" for pair in args.set]
                                     + (["--name", args.name] if args.name != ENROLLED else []))
        report["fit_config"] = fit_config.to_dict()
        report_path.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report.get("mean", {})))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
