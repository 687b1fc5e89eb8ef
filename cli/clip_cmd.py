"""`rewind clip make`: a clip from one's own recording."""

from __future__ import annotations

import argparse
import sys

from cli.common import CommandError, print_json


def add_parser(sub) -> None:
    clip = sub.add_parser("clip", help="make a clip (what `rewind track` reads) from your own recording",
                          description="The clip format: a folder of rig.json, poses.json and the stereo images.")
    which = clip.add_subparsers(dest="action", metavar="ACTION", required=True)
    make = which.add_parser(
        "make",
        help="a clip from stereo frames (folders or videos), a TUM trajectory and a rig.json",
        description=(
            "Pair the left and right frames, give each its camera poses from the trajectory (interpolated at "
            "the frame's time) and write a clip folder. The trajectory is a TUM file (timestamp tx ty tz qx qy "
            "qz qw: seconds, metres, the pose of the left camera or of the rig's device frame in the world), "
            "in a gravity-aligned world with Z up and the floor at z = 0 (--floor-z otherwise), as SLAM with an "
            "IMU gives it. Frame times come from the file names when they are numbers (seconds, or nanoseconds "
            "above 1e12), else from the frame rate, starting at the trajectory's first pose. Frames are "
            "resampled to --fps, the rate the shipped models were trained at."
        ),
        epilog=("Example: rewind clip make --left cam0/ --right cam1/ --trajectory traj.txt --trajectory-of left "
                "--rig my-rig.json --out my-clip"),
    )
    make.add_argument("--left", required=True, metavar="DIR|VIDEO", help="the left camera's frames (PNG/JPEG) or video")
    make.add_argument("--right", required=True, metavar="DIR|VIDEO", help="the right camera's frames or video")
    make.add_argument("--trajectory", required=True, metavar="FILE",
                      help="TUM trajectory: timestamp tx ty tz qx qy qz qw per line")
    make.add_argument("--trajectory-of", required=True, choices=("left", "device"),
                      help="whose poses the trajectory holds: the left camera's, or the rig's device frame's (the "
                           "midpoint of the cameras, as in rig.json)")
    make.add_argument("--rig", required=True, metavar="RIG.json", help="the rig (see `rewind rig make`)")
    make.add_argument("--out", required=True, metavar="CLIP_DIR", help="the clip folder to write (must not exist)")
    make.add_argument("--fps", type=float, default=30.0, help="the clip's frame rate (default 30, as the shipped "
                                                              "models were trained)")
    make.add_argument("--frame-rate", type=float, metavar="FPS",
                      help="the recording's frame rate, when the frame names are not times (default: a video's own)")
    make.add_argument("--time-offset", type=float, default=0.0, metavar="S",
                      help="seconds added to the frame times to put them on the trajectory's clock")
    make.add_argument("--floor-z", type=float, default=0.0, metavar="Z",
                      help="the floor's z in the trajectory's world (default 0)")
    make.add_argument("--max-gap", type=float, default=0.1, metavar="S",
                      help="the longest gap between trajectory poses to interpolate across (default 0.1 s)")
    make.add_argument("--json", action="store_true", help="print a JSON summary")
    make.set_defaults(run=run_make)


def run_make(args: argparse.Namespace) -> int:
    from body.cameras import load_rig
    from body.recording import make_clip
    from body.trajectory import load_tum

    for flag in ("fps", "frame_rate", "max_gap"):
        value = getattr(args, flag)
        if value is not None and not value > 0:
            raise CommandError(f"--{flag.replace('_', '-')} {value}: expected a positive number")
    summary = make_clip(args.left, args.right, load_tum(args.trajectory), load_rig(args.rig), args.out,
                        args.trajectory_of, args.fps, args.frame_rate, args.time_offset, args.floor_z, args.max_gap)
    for warning in summary["warnings"]:
        print(f"rewind clip make: warning: {warning}", file=sys.stderr)
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {summary['out']}: {summary['frames']} stereo frames at {summary['fps']:g} fps "
              f"({summary['seconds']} s, from {summary['recorded_frames']} recorded, "
              f"{summary['outside_trajectory']} of them outside the trajectory)")
    return 0
