"""Enrolment speed and accuracy on rendered synthetic photo sets.

For each identity: `rewind synth photos` (10 photos, true 2D keypoints + 3 px noise and
depth under a random scale and shift as sidecars), then the full enrolment (`FitConfig`'s
iterations) on this CPU; its seconds (reading the photos, the front-end's detection and
the fit) and those of the fit alone, the exemplar PA-MPJPE against the true
poses (all 56 keypoints and the 16 body ones), the fitted height error and the mean
bone-length error. Identities are test-split identities of the benchmark (seeds from
200000), never used to tune the fit. With `--keypoints mediapipe` or `network` the
photos have no sidecars and that front-end finds the keypoints
(`enrolment_mediapipe.json`, `enrolment_network.json`).

Baselines that ignore the photos, in the same report: the rest pose of the true body
and the prior's mode pose (the fit with no data terms) for the exemplar PA-MPJPE, and
the body of the given height with the mean shape for the bone lengths (the height is an
input, so its error is no test of the photos).

    python -m benchmarks.enrolment [--identities 5] [--keypoints sidecars|mediapipe|network] [--set NAME=VALUE]

`--set` changes one FitConfig value to try it; the report is then only printed unless
`--out` is given.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from dataclasses import replace

import numpy as np
import torch

from benchmarks import SET_HELP, fit_overrides, write_report
from body.geometry import procrustes_align
from body.identity import IdentityPrior, canonicalize
from body.models import load_body_model
from enroll.enrol import enrol
from enroll.evaluation import score
from enroll.fit import FitConfig
from synth.identity import SyntheticIdentity
from synth.photos import read_photo_truth, write_photos

MM = 1000.0


def _pa(fitted: torch.Tensor, true: torch.Tensor) -> float:
    """PA-MPJPE (mm) of (N, K, 3) poses against (N, K, 3)."""
    return float((procrustes_align(fitted, true) - true).norm(dim=-1).mean() * MM)


def baselines(body, truth: IdentityPrior, photo: Path, keypoints: str, config: FitConfig) -> dict[str, float]:
    """What ignoring the photos scores: the rest pose and the prior's mode pose against
    every true exemplar, and the bones of the given height's mean-shape body."""
    true = torch.as_tensor(truth.exemplars)
    shape = torch.as_tensor([truth.shape], dtype=torch.float32)
    rest = canonicalize(body.rest_keypoints(shape)[0].double()).expand_as(true)
    prior_only = replace(config, w_2d=0.0, w_3d=0.0, w_depth=0.0, iterations=500, starts=1)
    mode = enrol([photo], truth.height_m, body, prior_only, progress=False, min_photos=1, keypoints=keypoints,
                 cue="none")
    mode_pose = canonicalize(mode.fit.keypoints[0].double()).expand_as(true)
    guess = body.shape_for_height(truth.height_m, body.default_shape())
    with torch.no_grad():
        bones = body.bone_lengths(guess)[0].double().numpy()
    return {"rest_pose_pa_mpjpe_body_mm": _pa(rest[:, :16], true[:, :16]),
            "rest_pose_pa_mpjpe_mm": _pa(rest, true),
            "prior_mode_pa_mpjpe_body_mm": _pa(mode_pose[:, :16], true[:, :16]),
            "prior_mode_pa_mpjpe_mm": _pa(mode_pose, true),
            "height_only_bone_length_error_mm": float(np.abs(bones - truth.bone_lengths).mean() * MM)}


GOALS = {"seconds": 60.0, "exemplar_pa_mpjpe_mm": 40.0, "height_error_mm": 10.0, "bone_length_error_mm": 15.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--identities", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=200000)
    p.add_argument("--noise-px", type=float, default=3.0)
    p.add_argument("--keypoints", choices=("sidecars", "mediapipe", "network"), default="sidecars")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=SET_HELP)
    p.add_argument("--out", help="default: benchmarks/results/enrolment.json, or enrolment_FRONTEND.json; "
                                 "with --set, none")
    args = p.parse_args(argv)
    config = replace(FitConfig(), **fit_overrides(args.set))
    bare = args.keypoints != "sidecars"
    out = args.out or (None if args.set else f"benchmarks/results/enrolment{'_' + args.keypoints if bare else ''}.json")
    body = load_body_model("anny")
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.identities):
        with tempfile.TemporaryDirectory() as tmp:
            folder = write_photos(body, SyntheticIdentity.from_seed(seed, body), Path(tmp) / "photos",
                                  sidecars=not bare, noise_px=0.0 if bare else args.noise_px)
            truth = read_photo_truth(folder)
            start = time.perf_counter()
            result = enrol(folder, truth.height_m, body, config, progress=False, keypoints=args.keypoints)
            seconds = time.perf_counter() - start
            base = baselines(body, truth, sorted(folder.glob("*.jpg"))[0], args.keypoints, config)
        row = {"identity_seed": seed, "seconds": round(seconds, 2), "fit_seconds": result.summary["seconds"],
               **{k: round(v, 2) for k, v in score(result, truth).items()}}
        row["baselines"] = {k: round(v, 2) for k, v in base.items()}
        rows.append(row)
        print(row)
    summary = {k: round(statistics.mean(r[k] for r in rows), 2) for k in rows[0]
               if k not in ("identity_seed", "baselines")}
    report = {
        "command": f"python -m benchmarks.enrolment --identities {args.identities} --first-seed {args.first_seed} "
                   + (f"--keypoints {args.keypoints}" if bare else f"--noise-px {args.noise_px}")
                   + "".join(f" --set {pair}" for pair in args.set),
        "photos_per_identity": 10, "fit_config": config.to_dict(), "torch_threads": torch.get_num_threads(),
        "mean": summary, "goals": GOALS,
        "meets_goals": {k: summary[k] <= v for k, v in GOALS.items()},
        "identities": rows,
    }
    report["baselines_mean"] = {k: round(statistics.mean(r["baselines"][k] for r in rows), 2)
                                for k in rows[0]["baselines"]}
    print(json.dumps(report["mean"]), report["meets_goals"])
    if out:
        write_report(out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
