"""What the README's main command prints, and how it moves with the model, the prior
and the seed: `enroll` of samples/photos, then `rewind track samples/clip` with the
student, the one-step cascade and the teacher with that profile (its exemplars, or for
the student also its height) and without, the student with the clip's own identity (its
true exemplars), and the mean-pose baseline (it ignores the cameras), over 5 diffusion
seeds, each scored as `rewind evaluate` scores it against samples/clip/gt.json.

    python -m benchmarks.sample_clip [--seeds 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import torch

from benchmarks import write_report
from body.keypoint_file import load_keypoints
from cli.enroll_cmd import main as enroll_main
from cli.main import main as rewind_main
from enroll.store import ProfileStore
from tracker.metrics import checked_metrics

ROOT = Path(__file__).resolve().parents[1]
CLIP, PHOTOS, HEIGHT_M = ROOT / "samples" / "clip", ROOT / "samples" / "photos", 1.685


def _run(command, argv: list[str]) -> None:
    if command(argv) != 0:
        raise SystemExit(f"failed: {' '.join(argv)}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", default="benchmarks/results/sample_clip.json")
    args = p.parse_args(argv)
    gt = torch.as_tensor(load_keypoints(CLIP / "gt.json").keypoints)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "profiles"
        _run(enroll_main, ["--photos", str(PHOTOS), "--height", str(HEIGHT_M), "--store", str(store)])
        profile = ["--store", str(store), "--profile-id", ProfileStore(store).list()[0].id]
        truth = ["--profile", str(CLIP / "gt.json")]  # the clip's own identity: its true exemplars
        for model, prior, who in (("student", "exemplar", profile), ("student", "none", []),
                                  ("student", "true exemplars", truth),
                                  ("student", "height", [*profile, "--prior", "height"]),
                                  ("onestep", "exemplar", profile), ("onestep", "none", []),
                                  ("teacher", "exemplar", profile), ("teacher", "none", []),
                                  ("mean-pose", "none", [])):
            runs = []
            for seed in range(1 if model == "mean-pose" else args.seeds):  # no sampling noise
                out = Path(tmp) / "result.json"
                _run(rewind_main, ["track", str(CLIP), "--out", str(out), "--model", model, "--seed", str(seed),
                                   *who])
                metrics, _ = checked_metrics(torch.as_tensor(load_keypoints(out).keypoints), gt)
                runs.append(metrics)
            row = {"model": model, "prior": prior, "seeds": len(runs)}
            for key in runs[0]:
                values = [r[key] for r in runs]
                row[key] = round(statistics.mean(values), 2)
                row[f"{key}_sd"] = round(statistics.stdev(values), 2) if len(values) > 1 else 0.0
            rows.append(row)
            print(f"{model:9s} {prior:9s} " + "  ".join(f"{k} {row[k]:6.1f} ± {row[k + '_sd']:.1f}"
                                                      for k in runs[0]))
    write_report(args.out, {"command": f"python -m benchmarks.sample_clip --seeds {args.seeds}",
                            "clip": str(CLIP.relative_to(ROOT)), "frames": len(gt), "units": "mm", "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
