"""Enrolment photos: an identity's 10 exemplar poses, each photographed full-body by a
third-person pinhole camera at a varied distance, angle and focal length.

A photo set folder holds `photo-00.jpg` ... and `gt.json`:

    {"format": "rewind.photos-gt/1", "identity": {identity prior: height, shape, bone
     lengths, and the 10 true poses in canonical form},
     "photos": [{"file": "photo-00.jpg", "camera": {pinhole dict, "T_world_cam": 4x4},
                 "keypoints2d": 56 x [u, v, visible], "keypoints3d": 56 x 3 (world)}]}

With sidecars, each photo also gets what enrolment reads from an external estimator:
`NAME.keypoints.json` ({"format": "rewind.photo-keypoints/1", "names": [56],
"keypoints": 56 x [u, v, score]}: the true keypoints plus Gaussian pixel noise, score 0
for keypoints hidden by the body) and `NAME.depth.npy` (float32 H x W, the person's
depth along the optical axis under a random scale and shift, NaN off the person).
The JPEGs carry the camera's focal length in their EXIF, as a phone's photos do.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from body import skeleton
from body.cameras import PinholeCamera
from body.identity import IdentityPrior, canonicalize
from synth.identity import SyntheticIdentity, stream
from synth.motion import Motion

PHOTOS_GT_FORMAT = "rewind.photos-gt/1"
PHOTO_KEYPOINTS_FORMAT = "rewind.photo-keypoints/1"


@dataclass(frozen=True)
class PhotoConfig:
    width: int = 480
    height: int = 640
    vertical_fov_deg: tuple[float, float] = (35.0, 60.0)
    azimuth_deg: float = 70.0  # camera within this of straight in front of the person
    camera_height_m: tuple[float, float] = (0.9, 1.7)
    fill: tuple[float, float] = (0.65, 0.85)  # share of the image height the body spans
    jpeg_quality: int = 92


def photo_camera(keypoints: np.ndarray, rng: np.random.Generator, config: PhotoConfig) -> tuple[PinholeCamera, np.ndarray]:
    """A pinhole camera (and its camera-to-world pose) that frames the body `(56, 3)`."""
    fov = math.radians(rng.uniform(*config.vertical_fov_deg))
    f = 0.5 * config.height / math.tan(fov / 2)
    camera = PinholeCamera(config.width, config.height, f, f, (config.width - 1) / 2, (config.height - 1) / 2)
    i = skeleton.INDEX
    left = keypoints[i["left_hip"]] - keypoints[i["right_hip"]] + keypoints[i["left_shoulder"]] - keypoints[i["right_shoulder"]]
    facing = math.atan2(-left[0], left[1])  # heading of the body's forward (left x up)
    azimuth = facing + math.radians(rng.uniform(-config.azimuth_deg, config.azimuth_deg))
    low, high = keypoints[:, 2].min(), keypoints[:, 2].max()
    centre = np.array([*keypoints[:, :2].mean(axis=0), 0.5 * (low + high)])
    # far enough that the body spans `fill` of the image height, whatever its pose
    extent = max(high - low, 1.2 * np.ptp(keypoints[:, :2], axis=0).max())
    distance = 0.5 * extent / math.tan(fov / 2) / rng.uniform(*config.fill) + 0.3
    position = centre + distance * np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    position[2] = rng.uniform(*config.camera_height_m)
    z = centre - position
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    pose[:3, 3] = position
    return camera, pose


def relative_depth(camera: PinholeCamera, view, rng: np.random.Generator) -> np.ndarray:
    """What a monocular depth estimator gives: the body's depth along the optical axis
    under an unknown scale and shift, NaN off the body."""
    scale, shift = rng.uniform(0.5, 2.0), rng.uniform(-1.0, 1.0)
    return np.where(view.body_mask, scale * axis_depth(camera, view) + shift, np.nan).astype(np.float32)


def axis_depth(camera: PinholeCamera, view) -> np.ndarray:
    """(H, W) depth along the optical axis (m) of a rendered view's ray distances."""
    v, u = np.mgrid[:camera.height, :camera.width]
    return view.depth / np.sqrt(1 + ((u - camera.cx) / camera.fx) ** 2 + ((v - camera.cy) / camera.fy) ** 2)


def write_jpeg(path: Path, image: np.ndarray, focal_px: float, quality: int) -> None:
    """An RGB photo as a camera would save it: a JPEG whose EXIF gives the focal length
    (a 4 mm lens on a sensor of the matching pixel pitch, and its 35 mm equivalent)."""
    from PIL import Image

    from body.cameras.pinhole import FULL_FRAME_DIAGONAL_MM

    picture = Image.fromarray(image)
    exif = picture.getexif()
    camera = exif.get_ifd(0x8769)
    lens_mm = 4.0
    camera[0x920A] = lens_mm  # FocalLength
    camera[0xA20E] = focal_px / lens_mm * 10.0  # FocalPlaneXResolution, pixels per cm
    camera[0xA20F] = focal_px / lens_mm * 10.0
    camera[0xA210] = 3  # FocalPlaneResolutionUnit: cm
    camera[0xA405] = round(focal_px * FULL_FRAME_DIAGONAL_MM / math.hypot(*picture.size))  # FocalLengthIn35mmFilm
    picture.save(path, quality=quality, exif=exif)


def write_photos(body, identity: SyntheticIdentity, out: str | Path, sidecars: bool = False, noise_px: float = 0.0,
                 config: PhotoConfig = PhotoConfig(), poses: Motion | None = None) -> Path:
    """Render the identity's exemplar poses (or the frames of `poses`) as enrolment
    photos into `out`; gt.json holds the identity prior with the poses shown as exemplars."""
    from synth.render import Appearance, BodySurface, Scene, render_view
    from synth.visibility import keypoint_occlusion

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = stream(identity.seed, "exemplars", 1)
    sidecar_rng = stream(identity.seed, "exemplars", 2)  # sidecars leave the photos unchanged
    given = poses is not None
    poses = poses if given else identity.exemplar_poses(body)
    with torch.no_grad():
        posed = body(identity.shape_tensor(), torch.as_tensor(poses.rotations, dtype=torch.float32),
                     torch.as_tensor(poses.translation, dtype=torch.float32))
    keypoints, vertices = posed.keypoints.double().numpy(), posed.vertices.double().numpy()
    surface = BodySurface.from_anny(body)
    appearance = Appearance.random(int(stream(identity.seed, "appearance").integers(2**31)))
    records = []
    for k, (kp, verts) in enumerate(zip(keypoints, vertices)):
        camera, pose = photo_camera(kp, rng, config)
        scene = Scene.random(int(rng.integers(2**31)), centre=tuple(kp[:, :2].mean(axis=0)))
        view = render_view(camera, pose, verts, surface, appearance, scene)
        uv, _ = camera.project_world(kp, pose)
        in_view, occluded = keypoint_occlusion(camera, pose, kp, view.depth)
        visible = in_view & ~occluded
        name = f"photo-{k:02d}"
        write_jpeg(out / f"{name}.jpg", view.image, camera.fx, config.jpeg_quality)
        if sidecars:
            noisy = uv + sidecar_rng.normal(scale=noise_px, size=uv.shape)
            scores = np.where(visible, 0.9, 0.0)
            (out / f"{name}.keypoints.json").write_text(json.dumps({
                "format": PHOTO_KEYPOINTS_FORMAT,
                "names": list(skeleton.KEYPOINT_NAMES),
                "keypoints": np.round(np.concatenate([noisy, scores[:, None]], axis=1), 3).tolist(),
            }))
            np.save(out / f"{name}.depth.npy", relative_depth(camera, view, sidecar_rng))
        records.append({
            "file": f"{name}.jpg",
            "camera": {**camera.to_dict(), "T_world_cam": pose.round(6).tolist()},
            "keypoints2d": np.round(np.concatenate([uv, visible[:, None]], axis=1), 3).tolist(),
            "keypoints3d": kp.round(6).tolist(),
        })
    prior = identity.prior(body)
    if given:
        prior = dataclasses.replace(prior, exemplars=canonicalize(keypoints))
    assert np.allclose(prior.exemplars, canonicalize(keypoints), atol=1e-5), "photos show the prior's exemplars"
    (out / "gt.json").write_text(json.dumps({"format": PHOTOS_GT_FORMAT, "identity": prior.to_dict(),
                                             "photos": records}))
    return out


def read_photo_truth(folder: str | Path) -> IdentityPrior:
    """The identity prior of a photo set written by `write_photos`, its exemplars the
    poses the photos show."""
    return IdentityPrior.from_dict(json.loads((Path(folder) / "gt.json").read_text())["identity"])
