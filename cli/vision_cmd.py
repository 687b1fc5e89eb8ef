"""`rewind vision`: train and evaluate the image front-ends."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from cli.common import CommandError, print_json


def add_parser(sub) -> None:
    p = sub.add_parser(
        "vision",
        help="train and evaluate the image front-ends (heatmap networks)",
        description=(
            "The image front-ends: 'ego', the heatmap network that finds the 56 keypoints (with a "
            "confidence each) in every view of the head-mounted rig, and 'photo', the one that finds "
            "them in a person crop of an enrolment photo with the person's relative depth and mask. "
            "Both learn from rendered frame sets (`rewind synth frames`)."
        ),
    )
    commands = p.add_subparsers(dest="vision_command", metavar="WHAT", required=True)
    train = commands.add_parser(
        "train",
        help="train a heatmap network on a frame set (resumes)",
        description=(
            "Random augmented batches (exposure, gamma, contrast, white balance, saturation, blur, "
            "noise; photo crops also of random margin, offset, tilt and mirroring), AdamW with warm-up "
            "and cosine decay. RUN_DIR/last.pt is written every few hundred steps and a rerun resumes "
            "from it; validation errors go to RUN_DIR/metrics.jsonl and the best weights to "
            "RUN_DIR/best.pt, which records the command, the data and the code version."
        ),
        epilog=("Example: rewind vision train --kind ego --data data/frames/ego-train "
                "--val-data data/frames/ego-val --out runs/ego-heatmap --steps 6000"),
    )
    train.add_argument("--kind", choices=("ego", "photo"), required=True)
    train.add_argument("--data", required=True, metavar="DIR", help="training frame set")
    train.add_argument("--val-data", metavar="DIR", help="validation frame set")
    train.add_argument("--out", required=True, metavar="RUN_DIR")
    train.add_argument("--steps", type=int, default=6000)
    train.add_argument("--batch-size", type=int, default=32)
    train.add_argument("--lr", type=float, default=2e-3)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--init", metavar="MODEL.pt",
                       help="start from this network's weights (a fine-tune, e.g. on another benchmark's frames)")
    train.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    train.add_argument("--json", action="store_true", help="print a JSON summary")
    train.set_defaults(run=run_train)

    evaluate = commands.add_parser(
        "evaluate",
        help="2D errors and PCK of a heatmap network on a frame set",
        description=(
            "Mean and median 2D error and PCK over all, body and hand keypoints that are in view: ego "
            "views in the rig's pixels (PCK at 5 and 10 px), photo crops as a share of the person "
            "box's longer side (PCK at 0.05, 0.1, 0.2)."
        ),
        epilog="Example: rewind vision evaluate --model vision/checkpoints/ego.pt --data data/frames/ego-val",
    )
    evaluate.add_argument("--model", required=True, metavar="MODEL.pt")
    evaluate.add_argument("--data", required=True, metavar="DIR", help="frame set")
    evaluate.add_argument("--json", action="store_true", help="print a JSON summary")
    evaluate.set_defaults(run=run_evaluate)

    calibrate = commands.add_parser(
        "calibrate",
        help="fit the synthetic detector noise to the ego network's errors; write a calibrated benchmark",
        description=(
            "Run the ego network on a rendered frame set it did not train on, measure its 2D errors "
            "(at the image centre, towards the image circle's edge, under occlusion, on the fingers, "
            "gross errors), how often it misses keypoints in view and its confidences, and fit the "
            "parameters of the synthetic detector-noise model to them. Writes the benchmark config with "
            "that noise (to build a dataset on which the tracker learns to read the network) and a "
            "report of the measurements beside those of the fitted noise model."
        ),
        epilog=("Example: rewind vision calibrate --model vision/checkpoints/ego.pt --data data/frames/ego-val "
                "--config benchmarks/configs/synthetic.yaml --out-config benchmarks/configs/synthetic-calibrated.yaml"),
    )
    calibrate.add_argument("--model", required=True, metavar="MODEL.pt", help="ego network checkpoint")
    calibrate.add_argument("--data", required=True, metavar="DIR", help="ego frame set (validation identities)")
    calibrate.add_argument("--config", required=True, metavar="BENCHMARK.yaml", help="the benchmark to calibrate")
    calibrate.add_argument("--out-config", required=True, metavar="BENCHMARK.yaml", help="calibrated config to write")
    calibrate.add_argument("--train-clips", type=int, metavar="N",
                           help="clips per identity of the calibrated train split (default: as the benchmark)")
    calibrate.add_argument("--report", default="benchmarks/results/calibration.json", metavar="JSON")
    calibrate.set_defaults(run=run_calibrate)

    detect = commands.add_parser(
        "detect-split",
        help="copy a benchmark split with the ego network's detections on its rendered clips (resumes)",
        description=(
            "Render every N-th clip of a benchmark split again (its motion, identity and camera poses, "
            "checked against the stored keypoints), find the keypoints in both views with the ego "
            "network, and write OUT/SPLIT with those detections in place of the simulated ones, every "
            "other field, the identities and the exemplar pool as stored. A tracker fine-tuned on it "
            "learns what the network's detections are worth. One shard at a time, so a rerun resumes; "
            "OUT/dataset.json records the network's digest and the source."
        ),
        epilog=("Example: rewind vision detect-split --model vision/checkpoints/ego.pt --data data/real-motion "
                "--split train --every 2 --workers 2 --out data/real-motion-detected-2"),
    )
    detect.add_argument("--model", required=True, metavar="MODEL.pt", help="ego network checkpoint")
    detect.add_argument("--data", required=True, metavar="DIR", help="benchmark dataset (`rewind synth dataset`)")
    detect.add_argument("--split", required=True, help="split to copy, e.g. train or val")
    detect.add_argument("--every", type=int, default=1, metavar="N", help="keep every N-th clip (default 1: all)")
    detect.add_argument("--shards", type=int, metavar="K",
                        help="only the split's first K shards (default: all): a smaller set in less time")
    detect.add_argument("--out", required=True, metavar="DIR", help="dataset to write (or finish)")
    detect.add_argument("--workers", type=int, default=1, metavar="N",
                        help="shards rendered at once, one process and one thread each (default 1)")
    detect.add_argument("--json", action="store_true", help="print a JSON summary")
    detect.set_defaults(run=run_detect_split)


def run_train(args: argparse.Namespace) -> int:
    from vision.config import EGO_NET, PHOTO_NET, HeatmapTrainConfig
    from vision.train import train

    for flag in ("data", "val_data"):
        value = getattr(args, flag)
        if value and not (Path(value) / "frames.json").is_file():
            raise CommandError(f"--{flag.replace('_', '-')} {value}: not a frame set (build it with `rewind synth frames`)")
    if args.steps < 1 or args.batch_size < 1:
        raise CommandError("--steps and --batch-size must be >= 1")
    if args.init and not Path(args.init).is_file():
        raise CommandError(f"--init {args.init}: no such checkpoint")
    config = HeatmapTrainConfig(kind=args.kind, data=args.data, val_data=args.val_data, steps=args.steps,
                                batch_size=args.batch_size, lr=args.lr, seed=args.seed, threads=args.threads,
                                init=args.init)
    try:
        best = train(args.out, EGO_NET if args.kind == "ego" else PHOTO_NET, config, progress=not args.json)
    except ValueError as error:  # an --init network of another architecture
        raise CommandError(str(error)) from error
    summary = {"out": str(args.out), "best": str(best), "config": dataclasses.asdict(config)}
    if args.json:
        print_json(summary)
    else:
        print(f"trained {args.kind} network: {best}")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from vision.checkpoint import load_checkpoint
    from vision.data import frame_set
    from vision.train import validate

    if not (Path(args.data) / "frames.json").is_file():
        raise CommandError(f"--data {args.data}: not a frame set (build it with `rewind synth frames`)")
    model, _ = load_checkpoint(args.model)
    kind = "ego" if not model.config.dense else "photo"
    metrics = validate(model, frame_set(kind, args.data, model.config))
    if args.json:
        print_json({"model": args.model, "data": args.data, **metrics})
    else:
        for key, value in metrics.items():
            print(f"{key:>20}: {value:.4f}")
    return 0


def ego_detections(model_path: str, data, rig) -> dict:
    """The shipped-style ego front-end on every view of a frame set: detections
    (N, 2, 56, 3) in the rig's pixels (misses zeroed), with the truth."""
    import numpy as np

    from tracker.frontend import EgoFrontEnd

    frontend = EgoFrontEnd.load(model_path)
    size = (rig.cameras[0].height, rig.cameras[0].width)
    found = []
    for a in range(0, len(data), 64):
        batch = data.batch(np.arange(a, min(a + 64, len(data))))
        found.append(frontend.detector.keypoints(frontend.detector.forward(batch["images"])["heatmaps"], size))
    return {"detections": frontend.drop_unsure(np.concatenate(found).reshape(-1, 2, 56, 3)),
            "uv": data.uv.reshape(-1, 2, 56, 2), "in_view": data.in_view.reshape(-1, 2, 56),
            "occluded": data.occluded.reshape(-1, 2, 56)}


def run_calibrate(args: argparse.Namespace) -> int:
    import json

    import numpy as np
    import yaml

    from body.cameras import load_rig
    from body.provenance import code_version
    from synth.dataset import BenchmarkConfig
    from tracker.calibration import fit_noise, measure
    from vision.checkpoint import load_checkpoint
    from vision.data import EgoViews

    if not (Path(args.data) / "frames.json").is_file():
        raise CommandError(f"--data {args.data}: not a frame set (build it with `rewind synth frames`)")
    if not Path(args.config).is_file():
        raise CommandError(f"--config {args.config}: no such file")
    config = BenchmarkConfig.load(args.config)
    model, _ = load_checkpoint(args.model)
    data = EgoViews(args.data, model.config)
    rig = load_rig(Path(args.data) / "rig.json")
    found = ego_detections(args.model, data, rig)
    truth = (found["uv"], found["in_view"], found["occluded"], rig)
    noise = fit_noise(found["detections"], *truth, base=config.detector)
    simulated = noise.apply(found["uv"], found["in_view"], found["occluded"], rig, np.random.default_rng(0))
    splits = dict(config.splits)
    if args.train_clips:
        splits["train"] = dataclasses.replace(splits["train"], clips_per_identity=args.train_clips)
    calibrated = dataclasses.replace(config, name=f"{config.name}-calibrated", detector=noise, splits=splits)
    command = (f"rewind vision calibrate --model {args.model} --data {args.data} --config {args.config} "
               f"--out-config {args.out_config}" + (f" --train-clips {args.train_clips}" if args.train_clips else ""))
    body = json.loads(json.dumps(calibrated.to_dict()))  # tuples as lists, as YAML writes them
    Path(args.out_config).write_text(
        f"# {config.name} with its detector noise fitted to the ego network's errors, written by\n# {command}\n"
        + yaml.safe_dump(body, sort_keys=False))
    report = {"command": command, "code_version": code_version(), "views": int(len(data)),
              "fitted_noise": noise.to_dict(), "base_noise": config.detector.to_dict(),
              "network": measure(found["detections"], *truth),
              "fitted_model": measure(simulated, *truth),
              "base_model": measure(config.detector.apply(found["uv"], found["in_view"], found["occluded"], rig,
                                                          np.random.default_rng(0)), *truth)}
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps({"fitted_noise": report["fitted_noise"]}, indent=1))
    print(f"wrote {args.out_config} and {args.report}")
    return 0


def run_detect_split(args: argparse.Namespace) -> int:
    from tracker.detected_dataset import build_detected_split

    if not (Path(args.data) / "dataset.json").is_file():
        raise CommandError(f"--data {args.data}: not a benchmark dataset (build it with `rewind synth dataset`)")
    if not Path(args.model).is_file():
        raise CommandError(f"--model {args.model}: no such file")
    try:
        summary = build_detected_split(args.data, args.out, args.split, args.model, args.every,
                                       workers=args.workers, progress=not args.json, shards=args.shards)
    except ValueError as e:
        raise CommandError(str(e)) from None
    if args.json:
        print_json({"out": str(args.out), "split": args.split, **summary})
    else:
        print(f"wrote {summary['clips']} clips of {args.split} with the ego network's detections to {args.out}")
    return 0
