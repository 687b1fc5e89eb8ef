"""The image front-end on the Table 1 test split: its 2D errors per view and per body
keypoint (`keypoint_errors`: with their median offset), how its gross
errors fall beside the simulated detector's (`gross_errors`), and tracking from its
detections against tracking from the simulated keypoints.

Every test clip of the benchmark is rendered again (the same motion, identity and camera
poses as the stored clip; the stored keypoints are checked to match), the egocentric
heatmap network finds the keypoints in both views, and the REWIND students track from
them. The detections are cached under data/frontend-cache/, keyed by the front-end's
checkpoint, so rerunning with other trackers does not render again.

    python -m benchmarks.frontend --seeds 5
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = ROOT / "tracker" / "checkpoints"


def rendered_detections(data: Path, split: str, frontend_path: Path, max_clips: int | None, cache: Path) -> dict:
    """Per clip: the front-end's detections (T, 2, 56, 3) and the true uv, in_view and
    occluded of the rendered clip, stacked over clips."""
    from body.progress import progress_bar
    from body.provenance import file_digest
    from synth.dataset import BenchmarkConfig, ClipMaker, split_shards
    from tracker.detected_dataset import render_and_detect
    from tracker.frontend import EgoFrontEnd

    file = cache / f"{split}-{max_clips or 'all'}-{file_digest(frontend_path)}.npz"
    if file.is_file():
        return dict(np.load(file))
    config = BenchmarkConfig.from_dict(json.loads((data / "dataset.json").read_text())["config"])
    maker = ClipMaker(config)
    frontend = EgoFrontEnd.load(frontend_path)
    out = {key: [] for key in ("detections", "uv", "in_view", "occluded")}
    clips = [(shard, n) for shard in split_shards(data, split)
             for n in range(len(np.load(shard / "clip_seed.npy")))][:max_clips]
    for shard, n in progress_bar(clips, desc="render + detect", unit="clip"):
        for key, value in render_and_detect(maker, frontend, split, shard, n).items():
            out[key].append(value)
    result = {key: np.stack(value) for key, value in out.items()}
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(file, **result)
    return result


def view_errors(found: dict) -> dict:
    """2D error and PCK (rig pixels) per view, over keypoints in view and over the visible
    ones; a missed keypoint counts as a miss for PCK and is left out of the mean error."""
    from vision.evaluation import PCK_PIXELS

    det, uv, in_view, occ = found["detections"], found["uv"], found["in_view"], found["occluded"]
    out = {}
    for v, view in enumerate(("left", "right")):
        d, t = det[:, :, v].reshape(-1, 56, 3), uv[:, :, v].reshape(-1, 56, 2)
        iv, oc = in_view[:, :, v].reshape(-1, 56), occ[:, :, v].reshape(-1, 56)
        error = np.linalg.norm(d[..., :2] - t, axis=-1)
        detected = d[..., 2] > 0
        for subset, mask in (("in_view", iv), ("visible", iv & ~oc)):
            for part, keys in (("body", slice(0, 16)), ("hands", slice(16, 56))):
                m, e, hit = mask[:, keys], error[:, keys], detected[:, keys]
                row = {"mean_px": float(e[m & hit].mean()), "median_px": float(np.median(e[m & hit])),
                       "detected": float(hit[m].mean())}
                for threshold in PCK_PIXELS:
                    row[f"pck@{threshold:g}px"] = float(((e <= threshold) & hit)[m].mean())
                out[f"{view}/{subset}/{part}"] = {k: round(x, 4) for k, x in row.items()}
    return out


def keypoint_errors(found: dict) -> dict:
    """Per body keypoint, over both views' visible and detected ones: how many, the median
    2D error and the median signed offset (u right, v down, rig pixels). A noise model of
    independent errors has offsets near 0; a front-end that places a keypoint elsewhere
    than the synthetic definition does not."""
    from body import skeleton

    det, uv = found["detections"], found["uv"]
    hit = found["in_view"] & ~found["occluded"] & (det[..., 2] > 0)
    offset = det[..., :2] - uv
    out = {}
    for name, k in list(skeleton.INDEX.items())[:skeleton.NUM_BODY]:
        o = offset[..., k, :][hit[..., k]]
        if len(o) < 20:  # too few to say
            continue
        out[name] = {"count": int(len(o)), "median_px": round(float(np.median(np.linalg.norm(o, axis=-1))), 2),
                     "median_du_px": round(float(np.median(o[:, 0])), 2),
                     "median_dv_px": round(float(np.median(o[:, 1])), 2)}
    return out


GROSS_PX = 20.0  # a detection this far from the truth is a gross error
LASTING_FRAMES = 5  # ... and one in a run of this many frames a lasting one


def gross_errors(detections: np.ndarray, uv: np.ndarray, visible: np.ndarray) -> dict:
    """How a detector's gross errors on the visible body keypoints fall: their share of
    the detections, the confidence on them against that on the others, and the share of
    them in runs of at least LASTING_FRAMES consecutive frames (a temporal model averages
    out a one-frame error, not a lasting one).
    detections (N, T, 2, 56, 3), uv (N, T, 2, 56, 2), visible (N, T, 2, 56)."""
    body = slice(0, 16)
    d, vis = detections[..., body, :], visible[..., body]
    detected = vis & (d[..., 2] > 0)
    gross = detected & (np.linalg.norm(d[..., :2] - uv[..., body, :], axis=-1) > GROSS_PX)
    # run length of each gross error along time: cumulative count reset at every non-gross frame
    g = np.moveaxis(gross, 1, -1).astype(int)  # (N, 2, 16, T)
    count = np.cumsum(g, axis=-1)
    reset = np.maximum.accumulate(np.where(g == 0, count, 0), axis=-1)
    run_so_far = count - reset
    ends = (g == 1) & (np.diff(g, axis=-1, append=0) == -1)  # last frame of each run
    lengths = run_so_far[ends]
    return {"detected_of_visible": round(float(detected.sum() / max(vis.sum(), 1)), 4),
            "gross_of_detected": round(float(gross.sum() / max(detected.sum(), 1)), 4),
            "confidence_gross": round(float(d[..., 2][gross].mean()), 3) if gross.any() else None,
            "confidence_other": round(float(d[..., 2][detected & ~gross].mean()), 3),
            f"gross_in_runs_of_{LASTING_FRAMES}_frames": round(float(lengths[lengths >= LASTING_FRAMES].sum()
                                                                     / max(lengths.sum(), 1)), 4)}


def simulated_detections(data: Path, split: str, max_clips: int | None) -> np.ndarray:
    """(N, T, 2, 56, 3) the split's stored simulated detections, in the clips' order."""
    from synth.dataset import split_shards

    return np.concatenate([np.load(shard / "detections.npy") for shard in split_shards(data, split)])[:max_clips]


def images_pair(value: str) -> tuple[str, str]:
    """`--images-pair BODY,HAND`: two checkpoint names."""
    names = tuple(name.strip() for name in value.split(","))
    if len(names) != 2 or not all(names):
        raise argparse.ArgumentTypeError(f"{value!r}: give two checkpoint names, BODY,HAND "
                                         "(e.g. body-student-images,hand-student-images)")
    return names


def main(argv: list[str] | None = None) -> int:
    import torch

    from cli.benchmark_cmd import COLUMNS, _cascade, _mean_pose_method, _one_step
    from tracker.evaluation import Method, evaluate
    from tracker.frontend import SHIPPED
    from tracker.pipeline import IMAGES_MODELS, MODEL_STEPS, STUDENT_MODELS

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default="data/synthetic")
    p.add_argument("--split", default="test")
    p.add_argument("--frontend", default=str(SHIPPED.relative_to(ROOT)))
    p.add_argument("--checkpoints", default=str(CHECKPOINTS.relative_to(ROOT)))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--max-clips", type=int)
    p.add_argument("--cache", default="data/frontend-cache")
    p.add_argument("--images-pair", metavar="BODY,HAND", type=images_pair,
                   help="the students fine-tuned for the front-end to report, by checkpoint name "
                        "(default: the shipped pair, tracker.pipeline.IMAGES_MODELS['student'])")
    p.add_argument("--out", default="benchmarks/results/frontend")
    args = p.parse_args(argv)
    torch.set_num_threads(2)
    data, checkpoints = Path(args.data), Path(args.checkpoints)
    found = rendered_detections(data, args.split, Path(args.frontend), args.max_clips, Path(args.cache))
    errors = view_errors(found)
    per_keypoint = keypoint_errors(found)
    visible = found["in_view"] & ~found["occluded"]
    gross = {"front-end": gross_errors(found["detections"], found["uv"], visible),
             "simulated": gross_errors(simulated_detections(data, args.split, args.max_clips), found["uv"], visible)}
    torch.set_num_threads(1)
    images = list(found["detections"])
    if args.images_pair:
        images_body, images_hand = args.images_pair
    else:
        images_body, images_hand = IMAGES_MODELS["student"]
        # a hand student of its own for the front-end where one is shipped, else the cascade's
        images_hand = images_hand if (checkpoints / f"{images_hand}.pt").is_file() else "hand-student"
    student = _cascade(checkpoints, *STUDENT_MODELS)
    fine_tuned_student = _cascade(checkpoints, images_body, images_hand)
    one_step = IMAGES_MODELS["onestep"]
    fine_tuned_one_step = _cascade(checkpoints, *one_step, steps=MODEL_STEPS["onestep"])
    rows = []
    for label, method, detections in (
        ("Mean pose (ignores the images)", _mean_pose_method(data), None),
        ("Triangulation, from simulated keypoints", Method("triangulate", deterministic=True), None),
        ("Triangulation, from images", Method("triangulate", deterministic=True), images),
        (f"REWIND student ({', '.join(STUDENT_MODELS)}), from simulated keypoints", student, None),
        (f"REWIND student ({', '.join(STUDENT_MODELS)}), from images", student, images),
        (f"REWIND student fine-tuned for the front-end ({images_body}, {images_hand}), from images",
         fine_tuned_student, images),
        (f"REWIND student fine-tuned for the front-end ({images_body}, {images_hand}), "
         "from simulated keypoints", fine_tuned_student, None),
        ("REWIND one-step (body-teacher, hand-separate, one step each), from simulated keypoints",
         _one_step(checkpoints), None),
        ("REWIND one-step (body-teacher, hand-separate, one step each), from images", _one_step(checkpoints), images),
        (f"REWIND one-step fine-tuned for the front-end ({', '.join(one_step)}, one step each), from images",
         fine_tuned_one_step, images),
        (f"REWIND one-step fine-tuned for the front-end ({', '.join(one_step)}, one step each), "
         "from simulated keypoints", fine_tuned_one_step, None),
    ):
        if method is None:
            rows.append({"method": label, "missing": "no checkpoint"})
            continue
        metrics = evaluate(method, data, args.split, args.seeds, args.max_clips, detections=detections)
        rows.append({"method": label, **{k: round(v, 2) for k, v in metrics.items()}})
        print(f"{label:70s} " + "  ".join(f"{metrics[c]:7.1f}" if c in metrics else "    n/a" for c in COLUMNS))
    from body.provenance import code_version

    command = (f"python -m benchmarks.frontend --data {args.data} --split {args.split} --frontend {args.frontend} "
               f"--checkpoints {args.checkpoints} --seeds {args.seeds}"
               + (f" --max-clips {args.max_clips}" if args.max_clips else "")
               + (f" --images-pair {','.join(args.images_pair)}" if args.images_pair else ""))
    report = {"title": f"Image front-end on the {args.split} split of {args.data}", "command": command,
              "code_version": code_version(), "clips": int(len(images)), "frames": int(sum(len(d) for d in images)),
              "view_errors": errors, "keypoint_errors": per_keypoint, "gross_errors": gross, "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(f"{args.out}.json").write_text(json.dumps(report, indent=1) + "\n")
    Path(f"{args.out}.md").write_text(_markdown(report))
    print(f"wrote {args.out}.json and {args.out}.md")
    return 0


def _markdown(report: dict) -> str:
    lines = [f"# {report['title']}", "", f"`{report['command']}`", "",
             f"{report['clips']} clips, {report['frames']} stereo frames.", "",
             "## 2D keypoints per view (rig pixels, 256 x 256)", "",
             "| View / keypoints / part | mean px | median px | detected | PCK@5px | PCK@10px |", "|---|---|---|---|---|---|"]
    for key, row in report["view_errors"].items():
        lines.append(f"| {key} | {row['mean_px']:.2f} | {row['median_px']:.2f} | {row['detected']:.3f} | "
                     f"{row['pck@5px']:.3f} | {row['pck@10px']:.3f} |")
    lines += ["", "## Visible body keypoints, both views (rig pixels; u right, v down)", "",
              "| Keypoint | detected | median px | median du | median dv |", "|---|---|---|---|---|"]
    for name, row in report["keypoint_errors"].items():
        lines.append(f"| {name} | {row['count']} | {row['median_px']:.2f} | {row['median_du_px']:.2f} | "
                     f"{row['median_dv_px']:.2f} |")
    columns = list(next(iter(report["gross_errors"].values())))
    lines += ["", f"## Gross errors (over {GROSS_PX:g} px) on the visible body keypoints, both views", "",
              "| Detector | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for name, row in report["gross_errors"].items():
        lines.append(f"| {name} | " + " | ".join(str(v) for v in row.values()) + " |")
    lines += ["", "## Tracking (mm, mean over seeds)", "", "| Method | MPJPE body | PA-MPJPE body | MPJPE hand | "
              "PA-MPJPE hand | Bone Err. | Foot Skate |", "|---|---|---|---|---|---|---|"]
    for row in report["rows"]:
        if "missing" in row:
            lines.append(f"| {row['method']} | (no checkpoint) | | | | | |")
            continue
        lines.append(f"| {row['method']} | " + " | ".join(f"{row[c]:.1f}" if c in row else "n/a" for c in (
            "mpjpe_body", "pa_mpjpe_body", "mpjpe_hand", "pa_mpjpe_hand", "bone_err", "foot_skate")) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
