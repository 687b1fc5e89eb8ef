"""Reading one person's enrolment photos: the image (to check it and learn its size and
focal length), and per photo the 2D keypoints, a 3D cue and relative depth, from a photo
front-end (`enroll.frontends`) or from sidecar files an external estimator left beside
it:

- `NAME.keypoints.json`: `{"keypoints": [[u, v, score], ...]}` (or a flat list of 3K
  numbers) in any layout of `body.layouts`, detected from the count or given as
  `"layout"`; a list of people under `"people"` (the largest is used); or a COCO(-
  WholeBody) annotation with `keypoints`, `foot_kpts`, `face_kpts`, `lefthand_kpts`,
  `righthand_kpts`.
- `NAME.depth.npy`: (H, W) relative depth of any scale and shift, larger = farther; NaN
  or inf off the person (the foreground is optional).
- `NAME.disparity.npy`: the same as a disparity or inverse depth (larger = nearer, as
  monocular depth networks such as MiDaS give): read as its negative, which over the
  small depth range of a body is an affine relative depth. A depth map is never guessed
  to be a disparity, as a wrong guess would turn the body front to back.

The fit's 3D cue, where no depth sidecar is given: with sidecar keypoints too, the
MediaPipe front-end's 3D landmarks (where installed, and when the person it finds is the
sidecar's: their keypoints agree within `CUE_AGREEMENT` of the person's size), else the
photo's 2D keypoints lifted to 3D by the shipped lifter (`enroll.lifter`).

Sidecars refer to the photo as displayed: its EXIF orientation applied, as viewers and
detectors show it. The size and intrinsics are those of the displayed photo too.

Intrinsics come from the EXIF focal length: the 35 mm equivalent (FocalLengthIn35mmFilm)
where given, as it holds for a resized photo too; else FocalLength with
FocalPlaneXResolution, which holds only at the sensor's full size. Without EXIF, a 35
mm-equivalent focal length of `DEFAULT_FOCAL_35MM` (a typical phone camera) is assumed.

Every photo is decoded once, by PIL, and never past `MAX_PHOTO_PIXELS` (checked from
the header, before anything is allocated): a JPEG larger than the photo network needs is
decoded at a reduced scale (the decoder's 1/2, 1/4 or 1/8 DCT scaling), a PNG over the
cap is refused. With sidecars the pixels are only checked to be readable, at the
smallest scale.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from body.cameras.pinhole import FULL_FRAME_DIAGONAL_MM
from body.layouts import LayoutError, detect_layout
from enroll.cues import mean_cue

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".webp")
DEFAULT_FOCAL_35MM = 28.0
KEYPOINT_SOURCES = ("auto", "sidecars", "mediapipe", "network")
CUE_AGREEMENT = 0.15  # median keypoint distance, as a share of the person box's longer side
MIN_KEYPOINTS = 6  # scored keypoints a photo needs to constrain a pose
CUES = ("auto", "both", "mediapipe", "lifter", "none")  # where the fit's 3D cue comes from
DEFAULT_CUE = "auto"
MAX_PHOTO_PIXELS = 2**24  # decoded at most (48 MB as RGB)
NETWORK_PIXELS = 2**22  # the photo network's input is a 192 x 144 crop: more is never needed
# EXIF tags
_ORIENTATION, _FOCAL_LENGTH, _FOCAL_35MM, _PLANE_X_RES, _PLANE_UNIT = 0x0112, 0x920A, 0xA405, 0xA20E, 0xA210
_TRANSPOSED = (5, 6, 7, 8)  # orientations that swap width and height
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}  # inch, cm, mm, um


class PhotoError(ValueError):
    """A photo (or its sidecar) that enrolment cannot use; the message names the file."""


@dataclass(frozen=True)
class Photo:
    path: Path
    width: int
    height: int
    focal_px: float
    focal_source: str  # "exif" or "default"
    keypoints: np.ndarray  # (56, 3) u, v (pixels), score in [0, 1]
    depth: np.ndarray | None  # (H, W) float32, NaN where unknown
    keypoint_source: str = "sidecar"  # or the front-end's name
    landmarks3d: np.ndarray | None = None  # (56, 3) the 3D cue, camera axes, NaN where unknown
    mask: np.ndarray | None = None  # (H, W) bool, the person

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """fx, fy, cx, cy."""
        return self.focal_px, self.focal_px, (self.width - 1) / 2, (self.height - 1) / 2


def photo_files(folder: str | Path) -> list[Path]:
    """The photos of `folder`, sorted by name."""
    root = Path(folder)
    if not root.is_dir():
        raise PhotoError(f"{folder}: not a folder")
    photos = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not photos:
        raise PhotoError(f"{folder}: no photos found (expected {', '.join(IMAGE_SUFFIXES)} files)")
    return photos


def focal_from_exif(exif, width: int, height: int) -> float | None:
    """Focal length in pixels from EXIF, or None."""
    sub = exif.get_ifd(0x8769) if hasattr(exif, "get_ifd") else {}
    tags = {**dict(exif), **dict(sub)}
    f35 = tags.get(_FOCAL_35MM)
    if f35 and float(f35) > 0:
        return float(f35) * math.hypot(width, height) / FULL_FRAME_DIAGONAL_MM
    focal, res, unit = tags.get(_FOCAL_LENGTH), tags.get(_PLANE_X_RES), tags.get(_PLANE_UNIT, 2)
    if focal and res and unit in _UNIT_MM and float(focal) > 0 and float(res) > 0:
        return float(focal) * float(res) / _UNIT_MM[unit]
    return None


def read_image_info(path: Path, max_pixels: int = MAX_PHOTO_PIXELS) -> tuple[int, int, float | None]:
    """Width, height and EXIF focal length (px) of an image; PhotoError if unreadable or
    over `max_pixels` even at a reduced scale."""
    width, height, focal, _ = decode_photo(path, 1, max_pixels)
    return width, height, focal


def decode_photo(path: Path, target_pixels: int, max_pixels: int = MAX_PHOTO_PIXELS
                 ) -> tuple[int, int, float | None, np.ndarray]:
    """The photo's full width, height and EXIF focal length (px), and its pixels (H', W', 3
    uint8 BGR): a larger JPEG reduced to at most `target_pixels` where its decoder can
    (1/8 scale at most), never more than `max_pixels`. All as displayed: the EXIF
    orientation applied."""
    from PIL import Image, ImageOps, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            width, height = image.size
            exif = image.getexif()
            if exif.get(_ORIENTATION) in _TRANSPOSED:
                width, height = height, width
            focal = focal_from_exif(exif, width, height)
            if image.format == "JPEG" and width * height > target_pixels:
                # draft picks the strongest reduction still at least the size asked for: asking for half
                # the side of `target_pixels` lands between a quarter of it and all of it
                scale = math.sqrt(target_pixels / (width * height)) / 2
                image.draft("RGB", (max(1, int(width * scale)), max(1, int(height * scale))))
            if image.size[0] * image.size[1] > max_pixels:
                raise PhotoError(f"{path.name}: {width} x {height} pixels, over the limit of {max_pixels} "
                                 "(only JPEGs can be decoded at a reduced scale)")
            # transposed after the reduced decode, so never at full size
            pixels = np.asarray(ImageOps.exif_transpose(image.convert("RGB")))[:, :, ::-1]
    except Image.DecompressionBombError:  # PIL's own, far higher limit, met at its header
        raise PhotoError(f"{path.name}: over the limit of {max_pixels} pixels") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise PhotoError(f"{path.name}: not a readable image ({e})") from None
    return width, height, focal, np.ascontiguousarray(pixels)


def _people(data) -> list:
    if isinstance(data, list) and data and isinstance(data[0], dict):
        return data
    if isinstance(data, dict) and isinstance(data.get("people"), list):
        return data["people"]
    return [data]


def _points(person, where: str) -> tuple[np.ndarray, str | None]:
    if not isinstance(person, dict) or "keypoints" not in person:
        raise PhotoError(f"{where}: expected an object with \"keypoints\"")
    parts = [person["keypoints"]] + [person[k] for k in ("foot_kpts", "face_kpts", "lefthand_kpts", "righthand_kpts")
                                     if k in person]
    try:
        points = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in parts])
    except (ValueError, TypeError):
        raise PhotoError(f"{where}: keypoints must be [u, v, score] triples") from None
    return np.nan_to_num(points, nan=0.0), person.get("layout")


def read_keypoints(path: Path) -> np.ndarray:
    """(56, 3) from a keypoint sidecar, in the toolkit's layout."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PhotoError(f"{path.name}: not a readable keypoint file ({e})") from None
    candidates = []
    for person in _people(data):
        points, layout = _points(person, path.name)
        try:
            mapped = detect_layout(len(points), layout).to_rewind(points)
        except LayoutError as e:
            raise PhotoError(f"{path.name}: {e}") from None
        scored = points[points[:, 2] > 0, :2]
        extent = float(np.ptp(scored, axis=0).prod()) if len(scored) > 1 else 0.0
        candidates.append((extent, mapped))
    keypoints = max(candidates, key=lambda c: c[0])[1]
    keypoints[:, 2] = np.clip(keypoints[:, 2], 0.0, 1.0)
    if (keypoints[:, 2] > 0).sum() < MIN_KEYPOINTS:
        raise PhotoError(f"{path.name}: fewer than {MIN_KEYPOINTS} keypoints with a score; no person to fit")
    return keypoints


def read_depth(path: Path, width: int, height: int, disparity: bool = False) -> np.ndarray:
    """(H, W) float32 relative depth (larger = farther), NaN where unknown."""
    try:
        depth = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise PhotoError(f"{path.name}: not a readable .npy depth map ({e})") from None
    if depth.shape != (height, width):
        raise PhotoError(f"{path.name}: depth map is {depth.shape}, the photo is {(height, width)}")
    depth = depth.astype(np.float32)
    depth[~np.isfinite(depth)] = np.nan
    if np.isnan(depth).all() or np.nanstd(depth) == 0:
        raise PhotoError(f"{path.name}: depth map has no usable values")
    return -depth if disparity else depth


def load_photo(path: str | Path, keypoints: str = "auto", cue: str = DEFAULT_CUE) -> Photo:
    """One photo with its keypoints, 3D cue and depth; PhotoError naming the file when it
    cannot be used. `keypoints`: "sidecars" reads them from the files beside it,
    "mediapipe" or "network" runs that front-end, "auto" reads the sidecars when there
    are any, else runs the best front-end installed. `cue` (one of `CUES`; none with a
    depth sidecar): "mediapipe" takes the front-end's 3D landmarks (for sidecar
    keypoints, MediaPipe's where installed and its person is the sidecar's), "lifter"
    lifts the photo's 2D keypoints (`enroll.lifter`), "both" takes the mean of the two
    (`enroll.cues.mean_cue`) or the one that gives one, "auto" the first of the two that
    gives one."""
    from enroll import frontends

    if keypoints not in KEYPOINT_SOURCES:
        raise ValueError(f"keypoints {keypoints!r}: expected one of {', '.join(KEYPOINT_SOURCES)}")
    if cue not in CUES:
        raise ValueError(f"cue {cue!r}: expected one of {', '.join(CUES)}")
    if keypoints in frontends.PREFERENCE and not frontends.available(keypoints):
        raise ValueError(f"the {keypoints} front-end is not installed (see the README's set-up)")
    path = Path(path)
    stem = path.with_suffix("")
    keypoint_file = stem.with_name(stem.name + ".keypoints.json")
    depth_files = [stem.with_name(stem.name + suffix) for suffix in (".depth.npy", ".disparity.npy")]
    if keypoints == "sidecars" and not keypoint_file.is_file():
        raise PhotoError(f"{path.name}: no keypoints; put {keypoint_file.name} beside it (2D whole-body keypoints "
                         f"from a pose estimator, see `enroll --help`)")
    use_sidecars = keypoints == "sidecars" or (keypoints == "auto" and keypoint_file.is_file())
    if use_sidecars:
        width, height, focal = read_image_info(path)
        points = read_keypoints(keypoint_file)
        both = [f for f in depth_files if f.is_file()]
        if len(both) > 1:
            raise PhotoError(f"{path.name}: both {both[0].name} and {both[1].name} given; keep one")
        depth = read_depth(both[0], width, height, disparity=both[0] is depth_files[1]) if both else None
        estimate = None
        if cue in ("auto", "both", "mediapipe") and depth is None and frontends.available("mediapipe"):
            estimate = _cue_for(path, points, width)
        source = "sidecar"
    else:
        front_end = frontends.best_available() if keypoints == "auto" else keypoints
        full_width, _, focal, pixels = decode_photo(path, NETWORK_PIXELS)
        # a reduced decode is the photo the fit sees: its size and focal length, scaled
        width, height, focal = pixels.shape[1], pixels.shape[0], focal and focal * pixels.shape[1] / full_width
        estimate = _estimate(path, front_end, pixels, focal or _default_focal(width, height))
        points, depth, source = estimate.keypoints, estimate.depth, front_end
    focal_source = "exif" if focal else "default"
    focal = focal or _default_focal(width, height)
    found = estimate.landmarks3d if cue in ("auto", "both", "mediapipe") and estimate is not None else None
    lifted = None
    if depth is None and (cue in ("both", "lifter") or (cue == "auto" and found is None)):
        from enroll.lifter import lift

        lifted = lift(points, focal, width, height)
    landmarks3d = mean_cue([c for c in (found, lifted) if c is not None])
    mask = None if estimate is None or use_sidecars else estimate.mask  # a sidecar photo's own size may differ
    return Photo(path, width, height, focal, focal_source, points, depth, source, landmarks3d, mask)


def _default_focal(width: int, height: int) -> float:
    return DEFAULT_FOCAL_35MM * math.hypot(width, height) / FULL_FRAME_DIAGONAL_MM


def _estimate(path: Path, front_end: str, image: np.ndarray, focal_px: float):
    from enroll.frontends import NoPersonError, estimate

    try:
        found = estimate(front_end, image, focal_px)
    except NoPersonError as e:
        raise PhotoError(f"{path.name}: {e}") from None
    if (found.keypoints[:, 2] > 0).sum() < MIN_KEYPOINTS:
        raise PhotoError(f"{path.name}: the {front_end} front-end found fewer than {MIN_KEYPOINTS} keypoints; "
                         "no person to fit")
    return found


def _cue_for(path: Path, points: np.ndarray, full_width: int):
    """MediaPipe's estimate for a photo with sidecar keypoints `points` (56, 3), when its
    person is the sidecar's; else None."""
    from enroll.frontends import NoPersonError, estimate

    _, _, focal, pixels = decode_photo(path, NETWORK_PIXELS)
    s = pixels.shape[1] / full_width
    try:
        found = estimate("mediapipe", pixels, focal * s if focal else _default_focal(*pixels.shape[1::-1]))
    except NoPersonError:
        return None
    both = (points[:, 2] > 0) & (found.keypoints[:, 2] > 0)
    scored = points[points[:, 2] > 0, :2]
    if both.sum() < MIN_KEYPOINTS:
        return None
    distance = np.median(np.linalg.norm(found.keypoints[both, :2] / s - points[both, :2], axis=1))
    return found if distance <= CUE_AGREEMENT * np.ptp(scored, axis=0).max() else None
