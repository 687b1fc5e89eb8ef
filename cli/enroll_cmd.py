"""`enroll`: photos of a person + their height -> an identity profile in the store."""

from __future__ import annotations

import argparse
import sys

from cli.common import CommandError, add_body_model_flags, print_json, run_guarded
from enroll import MIN_PHOTOS
from enroll.fit import FitConfig
from enroll.photos import CUES, DEFAULT_CUE, KEYPOINT_SOURCES


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="enroll",
        description=(
            "Enrol a person for identity-conditioned tracking. Fits one body shape and one pose per "
            "photo to the person's 2D whole-body keypoints, a 3D cue and relative depth, constrained by the "
            "given height and a pose prior learnt from real motion capture, and keeps 10 exemplar poses "
            "together with height, shape and bone lengths as a profile in the profile store. Give 10 or "
            "more full-body photos of one person in varied natural poses (with more, the 10 most different "
            "poses are kept; with fewer, all of them). "
            "Per-photo keypoints come from a photo front-end: MediaPipe Holistic where installed (56 "
            "keypoints with scores, metric 3D landmarks as the 3D cue, the person's mask), else the shipped "
            "photo network; or from sidecar files beside each photo when there are any: NAME.keypoints.json "
            "([u, v, score] per keypoint, in the toolkit's 56 layout, COCO 17, COCO-WholeBody 133, Sapiens "
            "308 or MediaPipe Holistic 75) and optionally NAME.depth.npy (relative depth, larger = farther, "
            "any scale and shift) or NAME.disparity.npy (larger = nearer), all of the photo as displayed "
            "(its EXIF orientation applied). The focal length comes from the photo's EXIF, else a 28 mm-equivalent "
            "lens is assumed. A photo that cannot be used (unreadable, no person found) is skipped with a "
            "warning; enrolment fails only when fewer than --min-photos remain. Photos are not kept unless "
            "--keep-photos."
        ),
        epilog="Example: enroll --photos ./me --height 1.75 --name alex --report me.png --json",
    )
    p.add_argument("--photos", required=True, metavar="DIR", help="folder of photos of one person (JPEG/PNG)")
    p.add_argument("--height", required=True, type=float, metavar="M", help="the person's standing height in metres")
    p.add_argument("--name", help="a label stored with the profile (the profile id is generated)")
    p.add_argument("--store", metavar="DIR", help="profile store folder (default: $REWIND_PROFILE_STORE or ./profiles)")
    p.add_argument("--keep-photos", action="store_true", help="store copies of the photos with the profile")
    p.add_argument("--report", metavar="PNG", help="also draw the fitted keypoints over each photo into this image")
    p.add_argument("--keypoints", choices=KEYPOINT_SOURCES, default="auto",
                   help="where keypoints come from: sidecar files, a front-end (mediapipe, or the toolkit's "
                        "photo network), or (auto, the default) the sidecars of each photo that has them and "
                        "the best installed front-end for the others")
    p.add_argument("--3d-cue", dest="cue", choices=CUES, default=DEFAULT_CUE,
                   help=f"the fit's 3D cue where no depth sidecar is given: MediaPipe's 3D landmarks (also for "
                        f"sidecar keypoints, when its person is the sidecar's), the 2D keypoints lifted to 3D by "
                        f"the shipped lifter, both (their mean), or none; auto: MediaPipe's where it gives one, else "
                        f"the lifter's (default {DEFAULT_CUE})")
    p.add_argument("--iterations", type=int, default=FitConfig.iterations,
                   help=f"optimiser iterations of the fit after its starting headings (default {FitConfig.iterations})")
    p.add_argument("--min-photos", type=int, default=MIN_PHOTOS, metavar="N",
                   help=f"usable photos needed, after skipping the unusable ones (default {MIN_PHOTOS})")
    p.add_argument("--json", action="store_true", help="print one JSON object describing the new profile")
    add_body_model_flags(p)
    return p


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from body.models import load_body_model
    from enroll.enrol import check_height, enrol
    from enroll.fit import FitConfig
    from enroll.photos import PhotoError, photo_files
    from enroll.store import ProfileStore, StoreError

    check_height(args.height)
    if args.iterations < 1:
        raise CommandError(f"--iterations {args.iterations}: expected a positive number")
    if args.min_photos < 1:
        raise CommandError(f"--min-photos {args.min_photos}: expected a positive number")
    try:
        photos = photo_files(args.photos)
    except PhotoError as e:
        raise CommandError(f"--photos {e}") from None
    body = load_body_model(args.body_model, args.model_dir)
    result = enrol(photos, args.height, body, replace(FitConfig(), iterations=args.iterations),
                   progress=not args.json, keypoints=args.keypoints, min_photos=args.min_photos,
                   cue=args.cue)
    if args.report:
        from enroll.report import draw_report

        draw_report(result.photos, result.fit.projected.numpy(), args.report)
    try:
        profile = ProfileStore(args.store).add(result.identity, args.name, result.summary,
                                               photos if args.keep_photos else None)
    except StoreError as e:
        raise CommandError(str(e)) from None
    s = result.summary
    if args.json:
        print_json({"id": profile.id, "name": profile.name, "height_m": args.height,
                    "num_exemplars": result.identity.num_exemplars,
                    "exemplars": result.identity.exemplars.round(5).tolist(), **s})
    else:
        print(profile.id)
        print(f"  {s['photos_used']} photos ({len(s['skipped_photos'])} skipped), {s['num_exemplars']} exemplar "
              f"poses, mean 2D residual "
              f"{s['mean_residual_px']:.1f} px, fitted height {s['fitted_height_m']:.3f} m "
              f"(given {args.height:.3f} m), {s['seconds']:.0f} s")
        for warning in s["warnings"]:
            print(f"  warning: {warning}")
        if args.report:
            print(f"  report: {args.report}")
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        return run_guarded("enroll", run, build_parser().parse_args(argv))
    except BrokenPipeError:  # output piped into `head` and the like; the profile is stored by then
        sys.stderr.close()  # nor the interpreter's own complaint when it flushes at exit
        return 0


if __name__ == "__main__":
    sys.exit(main())
