"""Enrolment speed and accuracy on rendered synthetic photo sets.

For each identity: `rewind synth photos` (10 photos, true 2D keypoints + 3 px noise and
depth under a random scale and shift as sidecars), then the full enrolment fit (3000
iterations) on this CPU; the seconds of the fit, the exemplar PA-MPJPE against the true
poses (all 56 keypoints and the 16 body ones), the fitted height error and the mean
bone-length error. Identities are test-split identities of the benchmark (seeds from
200000), never used to tune the fit. With `--keypoints network` the photos have no
sidecars and the photo network finds the keypoints (`enrolment_network.json`).

    python -m benchmarks.enrolment [--identities 5] [--keypoints sidecars|network]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

import torch

from benchmarks import write_report
from body.identity import IdentityPrior
from body.models import load_body_model
from enroll.enrol import enrol
from enroll.evaluation import score
from enroll.fit import FitConfig
from synth.identity import SyntheticIdentity
from synth.photos import write_photos

GOALS = {"seconds": 60.0, "exemplar_pa_mpjpe_mm": 40.0, "height_error_mm": 10.0, "bone_length_error_mm": 15.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--identities", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=200000)
    p.add_argument("--noise-px", type=float, default=3.0)
    p.add_argument("--keypoints", choices=("sidecars", "network"), default="sidecars")
    p.add_argument("--out", help="default: benchmarks/results/enrolment.json, or enrolment_network.json")
    args = p.parse_args(argv)
    network = args.keypoints == "network"
    out = args.out or f"benchmarks/results/enrolment{'_network' if network else ''}.json"
    body = load_body_model("anny")
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.identities):
        with tempfile.TemporaryDirectory() as tmp:
            folder = write_photos(body, SyntheticIdentity.from_seed(seed, body), Path(tmp) / "photos",
                                  sidecars=not network, noise_px=0.0 if network else args.noise_px)
            truth = IdentityPrior.from_dict(json.loads((folder / "gt.json").read_text())["identity"])
            result = enrol(folder, truth.height_m, body, FitConfig(), progress=False, keypoints=args.keypoints)
        row = {"identity_seed": seed, "seconds": result.summary["seconds"],
               **{k: round(v, 2) for k, v in score(result, truth).items()}}
        rows.append(row)
        print(row)
    summary = {k: round(statistics.mean(r[k] for r in rows), 2) for k in rows[0] if k != "identity_seed"}
    report = {
        "command": f"python -m benchmarks.enrolment --identities {args.identities} --first-seed {args.first_seed} "
                   + ("--keypoints network" if network else f"--noise-px {args.noise_px}"),
        "photos_per_identity": 10, "fit_config": FitConfig().to_dict(), "torch_threads": torch.get_num_threads(),
        "mean": summary, "goals": GOALS,
        "meets_goals": {k: summary[k] <= v for k, v in GOALS.items()},
        "identities": rows,
    }
    print(json.dumps(report["mean"]), report["meets_goals"])
    write_report(out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
