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


def run_train(args: argparse.Namespace) -> int:
    from vision.config import EGO_NET, PHOTO_NET, HeatmapTrainConfig
    from vision.train import train

    for flag in ("data", "val_data"):
        value = getattr(args, flag)
        if value and not (Path(value) / "frames.json").is_file():
            raise CommandError(f"--{flag.replace('_', '-')} {value}: not a frame set (build it with `rewind synth frames`)")
    if args.steps < 1 or args.batch_size < 1:
        raise CommandError("--steps and --batch-size must be >= 1")
    config = HeatmapTrainConfig(kind=args.kind, data=args.data, val_data=args.val_data, steps=args.steps,
                                batch_size=args.batch_size, lr=args.lr, seed=args.seed, threads=args.threads)
    best = train(args.out, EGO_NET if args.kind == "ego" else PHOTO_NET, config, progress=not args.json)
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
