"""The noise model of enrolled exemplars, fitted to enrolment itself: what `rewind train|distill
--exemplar-noise NOISE.json` corrupts an exemplar model's training exemplars with
(`tracker.augment.enrolment_like`).

Reads a split's enrolled exemplars (`benchmarks.enrolled_exemplars`, on the validation
split, which no table reads) beside the true poses photographed, both canonical, and
writes the share of exemplars that are another pose (`swap`: over 100 mm PA-MPJPE body, as
`enrolled.json` counts them); of the rest, the per-axis std of the rotation about the root
that best lays each one's body on its pose (`rotation_deg`), and the std per axis of a
Gaussian on each body keypoint whose draws are as far from their poses after Procrustes as
these exemplars are (`sigma_m`). Beside them, the errors of the enrolled
exemplars and of the noise model's draws from the true poses, which should agree.

    python -m benchmarks.enrolment_noise --data data/real-motion --split val --out benchmarks/results/real-motion/enrolment-noise.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import roma
import torch

from benchmarks.enrolled_exemplars import ENROLLED, FAILED_MM, MM, pa_each_mm
from synth.dataset import ExemplarPool
from tracker.augment import enrolment_like


def enrolled_pairs(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """(enrolled, truth), each (N, 56, 3) canonical, of every enrolled clip of a split."""
    identities = [int(s) for s in json.loads((folder / "identities.json").read_text())]
    pool = ExemplarPool.load(folder, identities)
    report = json.loads((folder / f"{ENROLLED}.json").read_text())
    enrolled, truth = [], []
    for name in report["clips"]:
        identity, clip = map(int, name.split("-"))
        exemplars = np.load(folder / ENROLLED / f"{name}.npy")
        photographed = pool.for_clip(identity, clip)
        if len(exemplars) != len(photographed):
            continue  # a photo enrolment dropped: which pose each exemplar is, is not known here
        enrolled.append(exemplars)
        truth.append(photographed)
    if not enrolled:
        raise SystemExit(f"{folder}: no enrolled clips; run `python -m benchmarks.enrolled_exemplars --split {folder.name}`")
    return np.concatenate(enrolled).astype(np.float64), np.concatenate(truth).astype(np.float64)


def fit(enrolled: np.ndarray, truth: np.ndarray) -> dict:
    """SHARE, the rotation's and M of the noise model, and the checks beside them."""
    failed = pa_each_mm(enrolled[:, :16], truth[:, :16]) > FAILED_MM
    kept, true = enrolled[~failed], truth[~failed]
    # the rotation about the root that best lays each exemplar's body on its pose's
    turn = roma.special_procrustes(torch.as_tensor(true[:, :16].transpose(0, 2, 1) @ kept[:, :16]))  # (N, 3, 3)
    rotation_rad = float(roma.rotmat_to_rotvec(turn).std(dim=0).mean())
    # the limbs' errors are correlated, which a Gaussian per keypoint is not: its std is the
    # one whose draws are as far from their poses after Procrustes as the kept exemplars
    # are (PA-MPJPE grows in proportion to it), not the std of their residuals
    target_mm = pa_each_mm(kept[:, :16], true[:, :16]).mean()
    sigma_m = 0.03
    for _ in range(4):
        drawn = enrolment_like(torch.as_tensor(true[None]), sigma_m, 0.0, 0.0, torch.Generator().manual_seed(0))[0]
        sigma_m *= target_mm / pa_each_mm(drawn.numpy()[:, :16], true[:, :16]).mean()
    drawn = enrolment_like(torch.as_tensor(truth[None]), sigma_m, rotation_rad, float(failed.mean()),
                           torch.Generator().manual_seed(0))[0].numpy()

    def compare(poses: np.ndarray) -> dict:
        return {"keypoint_error_mm": round(float(np.linalg.norm(poses - truth, axis=-1).mean() * MM), 1),
                "body_keypoint_error_mm": round(float(np.linalg.norm(poses - truth, axis=-1)[:, :16].mean() * MM), 1),
                "pa_mpjpe_body_mm": round(float(pa_each_mm(poses[:, :16], truth[:, :16]).mean()), 1)}

    return {"exemplars": len(enrolled), "swap": round(float(failed.mean()), 3),
            "rotation_deg": round(float(np.degrees(rotation_rad)), 2), "sigma_m": round(sigma_m, 4),
            "enrolled": compare(enrolled), "noise_model": compare(drawn)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default="data/real-motion", metavar="DIR")
    p.add_argument("--split", default="val", help="an enrolled split (default val: no table reads it)")
    p.add_argument("--out", metavar="FILE.json", help="also write the fit here")
    args = p.parse_args(argv)
    report = {"command": " ".join(["python -m benchmarks.enrolment_noise", "--data", args.data, "--split", args.split]
                                  + (["--out", args.out] if args.out else [])),
              **fit(*enrolled_pairs(Path(args.data) / args.split))}
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
