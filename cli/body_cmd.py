"""`rewind body`: build a body of a given height and show its keypoints and bones."""

from __future__ import annotations

import argparse

import torch

from body import skeleton
from body.models import load_body_model
from cli.common import CommandError, add_body_model_flags, print_json

GENDER = {"male": 0.0, "female": 1.0, "neutral": 0.5}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "body",
        help="build a body of a given standing height; print its 56 rest keypoints and bone lengths",
        description=(
            "Build an identity of exactly the given standing height with the body model, then print "
            "its measured height, the lengths of the skeleton's bones and the 56 whole-body keypoints "
            "of its rest pose (world frame: metres, Z up, feet on z = 0, facing -Y)."
        ),
        epilog="Example: rewind body --height 1.75 --gender female --json",
    )
    p.add_argument("--height", type=float, required=True, metavar="M", help="standing height in metres, e.g. 1.75")
    p.add_argument("--gender", choices=tuple(GENDER), help="Anny gender phenotype (default: neutral, or drawn from --seed)")
    p.add_argument(
        "--seed",
        type=int,
        help="draw a random adult build (age, muscle, weight, proportions) from this seed; "
        "without it the average adult is used",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    add_body_model_flags(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not 0.5 <= args.height <= 2.6:
        raise CommandError(f"--height {args.height} m is not a human standing height (0.5-2.6 m)")
    model = load_body_model(args.body_model, args.model_dir)
    if args.body_model == "anny":
        gender = GENDER[args.gender] if args.gender else None
        base = model.sample_shape(args.seed, gender) if args.seed is not None else model.shape_from_phenotype(
            gender=GENDER[args.gender or "neutral"])
    else:
        if args.gender or args.seed is not None:
            raise CommandError("--gender and --seed apply to the anny body model only")
        base = model.default_shape()
    with torch.no_grad():
        shape = model.shape_for_height(args.height, base)
        height = float(model.standing_height(shape)[0])
        keypoints = model.rest_keypoints(shape)[0].numpy()
        bones = model.bone_lengths(shape)[0].numpy()

    if args.json:
        print_json(
            {
                "body_model": model.name,
                "height_m": round(height, 6),
                "shape": dict(zip(model.shape_names, shape[0].tolist())),
                "names": list(skeleton.KEYPOINT_NAMES),
                "keypoints": keypoints.round(6).tolist(),
                "bone_lengths": dict(zip(skeleton.BONE_NAMES, bones.round(6).tolist())),
            }
        )
        return 0
    print(f"body model: {model.name}")
    print("shape:      " + ", ".join(f"{n}={v:.3f}" for n, v in zip(model.shape_names, shape[0].tolist())))
    print(f"standing height: {height:.3f} m\n")
    print(f"{'bone':34s} {'length (m)':>10s}")
    for name, length in zip(skeleton.BONE_NAMES, bones):
        print(f"{name:34s} {length:10.4f}")
    print(f"\n{'keypoint':20s} {'x':>8s} {'y':>8s} {'z':>8s}")
    for name, (x, y, z) in zip(skeleton.KEYPOINT_NAMES, keypoints):
        print(f"{name:20s} {x:8.4f} {y:8.4f} {z:8.4f}")
    return 0
