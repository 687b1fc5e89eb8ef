"""`rewind synth`: the synthetic world — clips, enrolment photos and benchmark datasets."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cli.common import CommandError, print_json


def add_parser(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="make synthetic clips, enrolment photos and datasets",
        description=(
            "The synthetic world: seeded identities (an Anny body, a height and a way of moving of "
            "their own) seen through a head-mounted stereo fisheye rig. Everything is reproducible "
            "from its seeds."
        ),
    )
    commands = p.add_subparsers(dest="synth_command", metavar="WHAT", required=True)

    clip = commands.add_parser(
        "clip",
        help="one clip in the clip format, with ground truth",
        description=(
            "Write one clip directory (rig.json, poses.json, keypoints2d.json, left.mp4/right.mp4, "
            "gt.json with the identity prior) of an identity performing a motion: the procedural "
            "source by default, or a motion-capture file (BVH, or CMU's ASF/AMC) retargeted onto the "
            "identity. Files of an earlier clip in DIR that this one does not write are removed."
        ),
        epilog=("Examples:\n  rewind synth clip --out clips/demo --seconds 10 --identity-seed 3\n"
                "  rewind synth clip --out clips/cmu --motion 11_01.amc --asf 11.asf --style none\n"
                "  rewind synth clip --out clips/dance --motion dance.bvh.gz --seconds 20"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    clip.add_argument("--out", required=True, metavar="DIR", help="clip directory to write (created)")
    clip.add_argument("--seconds", type=float, default=10.0, help="duration (default 10 s)")
    clip.add_argument("--identity-seed", type=int, default=0, metavar="N", help="which identity (default 0)")
    clip.add_argument("--clip-seed", type=int, default=0, metavar="N",
                      help="which motion and noise draw of that identity (default 0)")
    clip.add_argument("--motion", "--bvh", dest="motion", metavar="FILE",
                      help="body motion from motion capture instead of the procedural source: a .bvh / .bvh.gz "
                           "file, or an .amc / .amc.gz file with --asf (no unit needed: the motion is scaled "
                           "to the identity's body)")
    clip.add_argument("--asf", metavar="FILE", help="the ASF skeleton of an --motion .amc file (CMU's format)")
    clip.add_argument("--style", choices=("identity", "none"), default="identity",
                      help="identity (default): the identity's own way of moving (tempo, posture, arm swing, "
                           "fingers) over the motion; none: the motion as captured, on the identity's body, feet "
                           "on the floor (to check a clip against its source)")
    clip.add_argument("--mapping", metavar="JSON", help="joint-name mapping for a skeleton the toolkit does not recognise")
    clip.add_argument("--hand-bvh", metavar="FILE", help="finger motion from a hand-only BVH (ManipNet layout)")
    clip.add_argument("--rig", metavar="JSON",
                      help="cameras from a rewind.rig/1 file or an OCamCalib calibration (default: the built-in rig)")
    clip.add_argument("--no-render", action="store_true", help="skip the images: keypoint-level clip only")
    clip.add_argument("--no-pose-noise", action="store_true", help="report the true camera poses (no SLAM-like noise)")
    clip.add_argument("--json", action="store_true", help="print a JSON summary")
    clip.set_defaults(run=run_clip)

    photos = commands.add_parser(
        "photos",
        help="10 enrolment photos of an identity, with ground truth",
        description=(
            "Photograph an identity's 10 exemplar poses (full body, varied distance, angle and focal "
            "length) as JPEGs, with gt.json: the identity prior (height, shape, bone lengths, the 10 "
            "true poses in canonical form) and per-photo cameras, 2D and 3D keypoints."
        ),
        epilog="Example: rewind synth photos --out photos/me --identity-seed 3 --sidecars --noise-px 3",
    )
    photos.add_argument("--out", required=True, metavar="DIR", help="folder to write (created)")
    photos.add_argument("--identity-seed", type=int, default=0, metavar="N", help="which identity (default 0)")
    photos.add_argument("--sidecars", action="store_true",
                        help="also write NAME.keypoints.json and NAME.depth.npy beside each photo (what enroll reads)")
    photos.add_argument("--noise-px", type=float, default=0.0, metavar="P",
                        help="Gaussian pixel noise of the sidecar keypoints (default 0)")
    photos.add_argument("--json", action="store_true", help="print a JSON summary")
    photos.set_defaults(run=run_photos)

    dataset = commands.add_parser(
        "dataset",
        help="the sharded benchmark: train/val/test splits by identity",
        description=(
            "Write the synthetic benchmark a config describes (identities per split, clips, "
            "lengths, motion sources, noise): memory-mappable shards of clips plus each split's "
            "ground-truth identity priors. Interrupted builds resume where they stopped."
        ),
        epilog="Example: rewind synth dataset --out data/synthetic --config benchmarks/configs/synthetic.yaml",
    )
    dataset.add_argument("--out", required=True, metavar="DIR", help="dataset directory")
    dataset.add_argument("--config", required=True, metavar="BENCHMARK.yaml", help="the benchmark definition")
    dataset.add_argument("--splits", metavar="A,B", help="only these splits (default: all of the config)")
    dataset.add_argument("--json", action="store_true", help="print a JSON summary")
    dataset.set_defaults(run=run_dataset)

    frames = commands.add_parser(
        "frames",
        help="rendered images that train the image front-ends",
        description=(
            "Render the identities of one benchmark split as the image front-ends learn from them: "
            "'ego', stereo frames of the head-mounted rig (a few per second of each identity's "
            "clips, every clip in a room and light of its own) with the true 2D keypoints; "
            "'photo', full-body enrolment-style photos in many natural poses with 2D keypoints, "
            "depth and the body mask. Shards are memory-mappable; interrupted builds resume."
        ),
        epilog=("Example: rewind synth frames --kind ego --split train --out data/frames/ego-train "
                "--config benchmarks/configs/synthetic.yaml"),
    )
    frames.add_argument("--kind", choices=("ego", "photo"), required=True, help="which front-end the images train")
    frames.add_argument("--split", required=True, help="benchmark split whose identities are rendered (train, val, ...)")
    frames.add_argument("--out", required=True, metavar="DIR", help="frame-set directory")
    frames.add_argument("--config", required=True, metavar="BENCHMARK.yaml", help="the benchmark definition")
    frames.add_argument("--identities", type=int, metavar="N", help="only the split's first N identities")
    frames.add_argument("--per-identity", type=int, metavar="N",
                        help="ego: frames per clip (2 clips per identity, default 48); photo: photos (default 25)")
    frames.add_argument("--json", action="store_true", help="print a JSON summary")
    frames.set_defaults(run=run_frames)


def run_clip(args: argparse.Namespace) -> int:
    from body.models.anny_model import AnnyBody
    from body.clip import write_clip
    from synth.identity import SyntheticIdentity
    from synth.simulate import SimulationConfig, simulate

    if not 0 < args.seconds <= 600:
        raise CommandError(f"--seconds {args.seconds}: expected a duration in (0, 600]")
    for flag in ("mapping", "asf"):
        if getattr(args, flag) and not args.motion:
            raise CommandError(f"--{flag} applies to --motion")
    if args.style != "identity" and not args.motion:
        raise CommandError("--style applies to --motion (the procedural source is always in the identity's style)")
    start = time.perf_counter()
    body = AnnyBody()
    identity = SyntheticIdentity.from_seed(args.identity_seed, body)
    if args.motion or args.hand_bvh:
        from synth.retarget import file_motion

        motion = file_motion(body, identity, args.seconds, args.clip_seed, args.motion, args.asf, args.mapping,
                             args.hand_bvh, style=args.style == "identity")
    else:
        motion = identity.natural_motion(body, args.seconds, args.clip_seed)
    from synth.rig import default_rig, rig_from_file

    config = SimulationConfig(pose_noise=None) if args.no_pose_noise else SimulationConfig()
    rig = rig_from_file(args.rig) if args.rig else default_rig(config.rig)
    clip = simulate(body, identity, motion, args.clip_seed, config, rig=rig, render=not args.no_render)
    out = write_clip(
        args.out,
        rig=rig,
        camera_poses=clip.camera_poses,
        fps=clip.fps,
        keypoints2d=clip.observations["detections"],
        gt=clip.ground_truth(),
        images=clip.images,
    )
    summary = {
        "out": str(Path(out)),
        "frames": len(clip.keypoints),
        "fps": clip.fps,
        "identity_seed": args.identity_seed,
        "height_m": round(identity.height_m, 4),
        "rendered": clip.images is not None,
        "visible_fraction": round(float(clip.observations["visible"].mean()), 4),
        "seconds": round(time.perf_counter() - start, 2),
    }
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {summary['out']}: {summary['frames']} frames of identity {args.identity_seed} "
              f"({summary['height_m']:.2f} m), {100 * summary['visible_fraction']:.0f}% of keypoints visible, "
              f"{summary['seconds']:.1f} s")
    return 0


def run_photos(args: argparse.Namespace) -> int:
    from body.models.anny_model import AnnyBody
    from synth.identity import SyntheticIdentity
    from synth.photos import write_photos

    if args.noise_px < 0:
        raise CommandError(f"--noise-px {args.noise_px}: must be >= 0")
    if args.noise_px and not args.sidecars:
        raise CommandError("--noise-px applies to --sidecars")
    body = AnnyBody()
    identity = SyntheticIdentity.from_seed(args.identity_seed, body)
    out = write_photos(body, identity, args.out, sidecars=args.sidecars, noise_px=args.noise_px)
    summary = {"out": str(out), "photos": len(list(out.glob("photo-*.jpg"))), "identity_seed": args.identity_seed,
               "height_m": round(identity.height_m, 4), "sidecars": args.sidecars}
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {summary['photos']} photos of identity {args.identity_seed} ({summary['height_m']:.2f} m) to {out}")
    return 0


def run_dataset(args: argparse.Namespace) -> int:
    import json

    from synth.dataset import BenchmarkConfig, build_dataset

    if not Path(args.config).is_file():
        raise CommandError(f"--config {args.config}: no such file")
    config = BenchmarkConfig.load(args.config)
    splits = args.splits.split(",") if args.splits else None
    unknown = [s for s in splits or [] if s not in config.splits]
    if unknown:
        raise CommandError(f"--splits: {', '.join(unknown)} not in {args.config} (it has {', '.join(config.splits)})")
    out = build_dataset(args.out, config, splits, progress=not args.json)
    summary = json.loads((out / "dataset.json").read_text())
    if args.json:
        print_json({"out": str(out), "splits": summary["splits"], "motion_files": summary["motion_files"]})
    else:
        for name, split in summary["splits"].items():
            print(f"{name}: {split['clips']} clips of {split['frames_per_clip']} frames in {split['shards']} shards")
    return 0


def run_frames(args: argparse.Namespace) -> int:
    import json

    from synth.dataset import BenchmarkConfig
    from synth.frames import EgoFrameSet, PhotoFrameSet, build_ego_frames, build_photo_frames

    if not Path(args.config).is_file():
        raise CommandError(f"--config {args.config}: no such file")
    config = BenchmarkConfig.load(args.config)
    if args.split not in config.splits:
        raise CommandError(f"--split {args.split}: not in {args.config} (it has {', '.join(config.splits)})")
    split = config.splits[args.split]
    count = split.identities if args.identities is None else args.identities
    if not 0 < count <= split.identities:
        raise CommandError(f"--identities {args.identities}: the split has {split.identities}")
    if args.per_identity is not None and args.per_identity < 1:
        raise CommandError(f"--per-identity {args.per_identity}: must be >= 1")
    per = {} if args.per_identity is None else {"frames_per_clip" if args.kind == "ego" else "photos_per_identity":
                                                 args.per_identity}
    if args.kind == "ego":
        out = build_ego_frames(args.out, EgoFrameSet(count, split.first_identity_seed, **per), config, not args.json)
    else:
        out = build_photo_frames(args.out, PhotoFrameSet(count, split.first_identity_seed, **per), config, not args.json)
    summary = json.loads((out / "frames.json").read_text())
    if args.json:
        print_json({"out": str(out), "kind": args.kind, "frames": summary["frames"]})
    else:
        print(f"{out}: {summary['frames']} {args.kind} frames of {count} identities")
    return 0
