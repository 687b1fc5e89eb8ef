"""`enroll`: photos of a person + their height -> an identity profile."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cli.common import CommandError, add_body_model_flags, run_guarded

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".webp")
HEIGHT_RANGE_M = (0.5, 2.5)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="enroll",
        description=(
            "Enrol a person for identity-conditioned tracking. Fits one body shape and one pose per "
            "photo to the person's 2D whole-body keypoints and relative depth, constrained by the given "
            "height, and keeps 10 exemplar poses together with height, shape and bone lengths as a "
            "profile in the profile store. Give 10 or more ordinary full-body photos in varied natural "
            "poses. Per-photo keypoints and depth come from sidecar files beside each photo "
            "(NAME.keypoints.json, NAME.depth.npy)."
        ),
        epilog="Example: enroll --photos ./me --height 1.75 --name alex --json",
    )
    p.add_argument("--photos", required=True, metavar="DIR", help="folder of photos of one person (JPEG/PNG)")
    p.add_argument("--height", required=True, type=float, metavar="M", help="the person's standing height in metres")
    p.add_argument("--name", help="a label stored with the profile (the profile id is generated)")
    p.add_argument("--store", metavar="DIR", help="profile store folder (default: ./profiles)")
    p.add_argument("--report", metavar="PNG", help="also draw the fitted keypoints over each photo into this image")
    p.add_argument("--json", action="store_true", help="print one JSON object describing the new profile")
    add_body_model_flags(p)
    return p


def photo_files(folder: str) -> list[Path]:
    """The photos of `folder`, sorted; a clear error when there are none."""
    root = Path(folder)
    if not root.is_dir():
        raise CommandError(f"--photos {folder}: not a folder")
    photos = sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not photos:
        raise CommandError(f"--photos {folder}: no photos found (expected {', '.join(IMAGE_SUFFIXES)} files)")
    return photos


def run(args: argparse.Namespace) -> int:
    lo, hi = HEIGHT_RANGE_M
    if not lo <= args.height <= hi:
        raise CommandError(f"--height {args.height}: expected a standing height in metres between {lo} and {hi}")
    photos = photo_files(args.photos)
    # The fitting stage is not in this release yet: stop before writing anything.
    raise CommandError(
        f"found {len(photos)} photos, but body fitting is not available in this version of the toolkit; "
        "nothing was written"
    )


def main(argv: list[str] | None = None) -> int:
    return run_guarded("enroll", run, build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
