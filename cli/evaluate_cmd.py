"""`rewind evaluate`: every metric between a prediction and its ground truth."""

from __future__ import annotations

import argparse

import torch

from body.keypoint_file import load_keypoints
from cli.common import CommandError, print_json
from tracker.metrics import CONTACT_HEIGHT_M, checked_metrics

LABELS = {
    "mpjpe_body": "MPJPE body",
    "pa_mpjpe_body": "PA-MPJPE body",
    "mpjpe_hand": "MPJPE hand (wrist-relative)",
    "pa_mpjpe_hand": "PA-MPJPE hand",
    "bone_err": "Bone Err.",
    "foot_skate": "Foot Skate (per frame)",
    "foot_height_err": "Foot Height Err. (contact)",
}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "evaluate",
        help="metrics (mm) between two keypoint sequence files",
        description=(
            "Compare a predicted keypoint sequence with its ground truth (both rewind.keypoints/1 files "
            "of equal length) and print MPJPE and PA-MPJPE for body and hands, bone-length error and "
            "foot skate, in millimetres. Hands are measured relative to their wrists; PA- metrics align "
            "each frame with a similarity transform first. Foot skate is the predicted ankle/toe keypoints' "
            "horizontal slide per frame while the true one is in floor contact (below "
            f"{CONTACT_HEIGHT_M['ankle']} m / {CONTACT_HEIGHT_M['toe']} m), and Foot Height Err. their height "
            "error in those frames. "
            "A metric that cannot be computed (the hand metrics and Bone Err. of a prediction tracked without a "
            'hand model) is n/a: null in --json, with the reason under "undefined".'
        ),
        epilog="Example: rewind evaluate --pred result.json --gt clip/gt.json --json",
    )
    p.add_argument("--pred", required=True, metavar="PRED.json", help="predicted keypoint sequence")
    p.add_argument("--gt", required=True, metavar="GT.json", help="ground-truth keypoint sequence")
    p.add_argument("--json", action="store_true", help="print one JSON object with the metrics")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    pred, gt = load_keypoints(args.pred), load_keypoints(args.gt)
    if len(pred) != len(gt):
        raise CommandError(f"{args.pred} has {len(pred)} frames but {args.gt} has {len(gt)}; they must match")
    metrics, reasons = checked_metrics(torch.as_tensor(pred.keypoints), torch.as_tensor(gt.keypoints))
    if args.json:
        print_json({**{k: None if v is None else round(v, 4) for k, v in metrics.items()}, "undefined": reasons,
                    "frames": len(gt), "units": "mm"})
        return 0
    print(f"{len(gt)} frames")
    for key, value in metrics.items():
        print(f"{LABELS[key]:30s} " + (f"{value:9.2f} mm" if value is not None else f"      n/a    {reasons[key]}"))
    return 0
