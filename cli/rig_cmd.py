"""`rewind rig make`: a rig.json from one's own stereo calibration."""

from __future__ import annotations

import argparse
import math

from cli.common import CommandError, print_json


def add_parser(sub) -> None:
    rig = sub.add_parser("rig", help="make a rig.json (rewind.rig/1) from your own stereo calibration",
                         description="The stereo rig of a clip: both cameras' lens models and their placement.")
    which = rig.add_subparsers(dest="action", metavar="ACTION", required=True)
    make = which.add_parser(
        "make",
        help="a rig.json from an OpenCV fisheye stereo calibration or a Kalibr camchain",
        description=(
            "Read a stereo calibration and write the rig: an OpenCV cv2.fisheye.stereoCalibrate result (K1, D1, "
            "K2, D2, R, T with x_right = R x_left + T, and image_width, image_height), as YAML (the %YAML:1.0 of "
            "cv2.FileStorage or plain) or JSON; or a Kalibr camchain YAML (cam0 = left, cam1 = right, "
            "pinhole-equi or pinhole-none), whose lenses become the equidistant fisheye model of cv2.fisheye; or "
            "two OCamCalib (Scaramuzza) JSON calibrations, left then right, with --extrinsics. The device frame "
            "is the midpoint of the two cameras, with the left camera's axes."
        ),
        epilog="Example: rewind rig make camchain.yaml --fov 190 --out my-rig.json",
    )
    make.add_argument("calibration", nargs="+", metavar="CALIBRATION",
                      help="OpenCV YAML/JSON or Kalibr camchain YAML; or the left and the right OCamCalib JSON")
    make.add_argument("--extrinsics", metavar="FILE",
                      help="with two OCamCalib files: YAML/JSON with R (3x3 or a rotation vector) and T, "
                           "x_right = R x_left + T")
    make.add_argument("--out", required=True, metavar="RIG.json")
    make.add_argument("--fov", type=float, default=180.0, metavar="DEG",
                      help="the equidistant lenses' full field of view in degrees: rays beyond half of it are "
                           "invalid (default 180; an OCamCalib file holds its own)")
    make.add_argument("--image-size", metavar="WxH",
                      help="the size of your recording's images when it differs from the calibration's: the "
                           "intrinsics are rescaled to it")
    make.add_argument("--json", action="store_true", help="print the rig as JSON")
    make.set_defaults(run=run_make)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        width = height = 0
    if width <= 0 or height <= 0:
        raise CommandError(f"--image-size {text}: expected WIDTHxHEIGHT in pixels, e.g. 640x480")
    return width, height


def run_make(args: argparse.Namespace) -> int:
    from body.cameras import StereoRig, save_rig
    from body.cameras.calibration_files import rescaled, rig_from_calibration, rig_from_ocam

    if not 0 < args.fov < 360:
        raise CommandError(f"--fov {args.fov}: expected degrees between 0 and 360")
    if len(args.calibration) > 2:
        raise CommandError("CALIBRATION: one stereo calibration, or two OCamCalib files (left, right)")
    if (len(args.calibration) == 2) != bool(args.extrinsics):
        raise CommandError("two OCamCalib calibrations (left, right) go with --extrinsics, and --extrinsics with them")
    if args.extrinsics:
        rig = rig_from_ocam(*args.calibration, args.extrinsics)
    else:
        rig = rig_from_calibration(args.calibration[0], math.radians(args.fov))
    if args.image_size:
        width, height = _size(args.image_size)
        rig = StereoRig(rescaled(rig.left, width, height), rescaled(rig.right, width, height),
                        rig.T_device_left, rig.T_device_right)
    save_rig(rig, args.out)
    if args.json:
        print_json(rig.to_dict())
    else:
        print(f"wrote {args.out}: {rig.left.model} {rig.left.width}x{rig.left.height} and {rig.right.model} "
              f"{rig.right.width}x{rig.right.height}, baseline {100 * rig.baseline:.1f} cm")
    return 0
