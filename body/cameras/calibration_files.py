"""A stereo rig from a calibration tool's own file, and intrinsics rescaled to another
image size.

Read (YAML, as `cv2.FileStorage` or any YAML writer writes it, or JSON):

- OpenCV `cv2.fisheye.stereoCalibrate`: `K1`, `D1`, `K2`, `D2` (3x3 and 4 coefficients
  of each camera), `R`, `T` with x_right = R x_left + T, and the image size as
  `image_width` and `image_height` (or `image_size` / `imageSize`: [w, h]).
- Kalibr's camchain: `cam0` (left) and `cam1` (right), each with `camera_model: pinhole`,
  `distortion_model: equidistant` (or `none`), `intrinsics` [fu, fv, pu, pv],
  `distortion_coeffs`, `resolution` [w, h]; `cam1.T_cn_cnm1` maps cam0 to cam1 coordinates.
- Two OCamCalib (Scaramuzza) calibrations in the UnrealEgo / EgoWholeMocap JSON, with
  an extrinsics file holding `R` (3x3, or a rotation vector) and `T` as OpenCV's above.

Both use pixel coordinates with the origin at the centre of the top-left pixel, as the
camera models here do. The device frame is put at the midpoint of the two cameras, with
the left camera's axes (what `tracker.features.device_poses` assumes).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from body.cameras.base import CameraModel
from body.cameras.equidistant import EquidistantCamera
from body.cameras.pinhole import PinholeCamera
from body.cameras.rig import StereoRig

OPENCV_KEYS = ("K1", "D1", "K2", "D2", "R", "T")


def rig_from_calibration(path: str | Path, fov: float = math.pi) -> StereoRig:
    """The rig of an OpenCV fisheye stereo or a Kalibr camchain file. fov (radians): the
    lenses' full field of view, beyond which rays are invalid."""
    path = Path(path)
    data = read_calibration(path)
    prefix = f"{path.name}: "
    if "cam0" in data:
        left, right, T_right_left = _kalibr(data, prefix, fov)
    elif "K1" in data:
        left, right, T_right_left = _opencv(data, prefix, fov)
    else:
        raise ValueError(f"{prefix}neither an OpenCV stereo calibration ({', '.join(OPENCV_KEYS)}) nor a Kalibr "
                         f"camchain (cam0, cam1); found keys {', '.join(map(str, data)) or 'none'}")
    return midpoint_rig(left, right, T_right_left)


def rig_from_ocam(left: str | Path, right: str | Path, extrinsics: str | Path) -> StereoRig:
    """The rig of two OCamCalib calibration files and the file of their R and T."""
    from body.cameras.ocam import load_ocam_json

    extrinsics = Path(extrinsics)
    T_right_left = _left_to_right(read_calibration(extrinsics), f"{extrinsics.name}: ")
    return midpoint_rig(load_ocam_json(left), load_ocam_json(right), T_right_left)


def midpoint_rig(left: CameraModel, right: CameraModel, T_right_left: np.ndarray) -> StereoRig:
    """A rig from the left-to-right camera transform (x_right = T_right_left x_left)."""
    R, t = np.asarray(T_right_left, dtype=np.float64)[:3, :3], np.asarray(T_right_left, dtype=np.float64)[:3, 3]
    half = -R.T @ t / 2  # the device origin in left-camera coordinates: halfway to the right camera
    T_device_left, T_device_right = np.eye(4), np.eye(4)
    T_device_left[:3, 3] = -half
    T_device_right[:3, :3], T_device_right[:3, 3] = R.T, half
    return StereoRig(left, right, T_device_left, T_device_right)


def rescaled(camera: CameraModel, width: int, height: int) -> CameraModel:
    """The same lens seen in images resized to width x height (intrinsics scaled)."""
    if (width, height) == (camera.width, camera.height):
        return camera
    if not isinstance(camera, (EquidistantCamera, PinholeCamera)):
        raise ValueError(f"rescaling a {camera.model} calibration is not supported: calibrate at {width}x{height}")
    sx, sy = width / camera.width, height / camera.height
    # pixel centres: u' + 0.5 = (u + 0.5) s
    scaled = dict(width=width, height=height, fx=camera.fx * sx, fy=camera.fy * sy,
                  cx=(camera.cx + 0.5) * sx - 0.5, cy=(camera.cy + 0.5) * sy - 0.5)
    if isinstance(camera, PinholeCamera):
        return PinholeCamera(**scaled)
    if camera.image_circle_radius is not None and not math.isclose(sx, sy, rel_tol=1e-3):
        raise ValueError(f"{camera.width}x{camera.height} to {width}x{height} changes the aspect ratio, which an image "
                         "circle cannot follow")
    radius = None if camera.image_circle_radius is None else camera.image_circle_radius * sx
    return EquidistantCamera(**scaled, k=camera.k, fov=camera.fov, image_circle_radius=radius)


def read_calibration(path: Path) -> dict[str, Any]:
    """A calibration file as plain Python values: OpenCV's FileStorage YAML (`%YAML:1.0`,
    `!!opencv-matrix`), other YAML or JSON."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read a calibration ({e})") from None
    if text.startswith("%YAML"):
        data = _file_storage(path)
    else:
        import yaml

        try:
            data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
        except (json.JSONDecodeError, yaml.YAMLError) as e:
            raise ValueError(f"{path.name}: not valid {path.suffix.lstrip('.').upper() or 'YAML'} ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path.name}: expected a mapping of calibration values, got {type(data).__name__}")
    return data


def _file_storage(path: Path) -> dict[str, Any]:
    import cv2

    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not storage.isOpened():
        raise ValueError(f"{path.name}: OpenCV cannot read this file")
    try:
        root = storage.root()
        return {key: _node_value(root.getNode(key)) for key in root.keys()}
    finally:
        storage.release()


def _node_value(node) -> Any:
    if node.isMap() and "data" in node.keys():  # !!opencv-matrix
        return node.mat().tolist()
    if node.isMap():
        return {key: _node_value(node.getNode(key)) for key in node.keys()}
    if node.isSeq():
        return [_node_value(node.at(i)) for i in range(node.size())]
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return node.real()
    return node.string()


def _array(data: dict, key: str, shape: tuple[int, ...], prefix: str) -> np.ndarray:
    if key not in data:
        raise ValueError(f"{prefix}{key}: missing")
    try:
        value = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        value = None
    if value is None or value.size != math.prod(shape) or not np.isfinite(value).all():
        raise ValueError(f"{prefix}{key}: expected {' x '.join(map(str, shape))} finite numbers, got {data[key]!r}")
    return value.reshape(shape)


def _fisheye(prefix: str, size: np.ndarray, fx, fy, cx, cy, k: np.ndarray | None, fov: float) -> CameraModel:
    width, height = (int(v) for v in size)
    try:
        if k is None:
            return PinholeCamera(width, height, fx, fy, cx, cy)
        return EquidistantCamera(width, height, fx, fy, cx, cy, k=tuple(k), fov=fov)
    except ValueError as e:
        hint = " (a smaller --fov may help)" if "theta_d" in str(e) else ""
        raise ValueError(f"{prefix}{e}{hint}") from None


def _opencv(data: dict, prefix: str, fov: float) -> tuple[CameraModel, CameraModel, np.ndarray]:
    if "image_width" in data or "image_height" in data:
        size = np.array([_array(data, "image_width", (1,), prefix)[0], _array(data, "image_height", (1,), prefix)[0]])
    else:
        key = next((k for k in ("image_size", "imageSize") if k in data), "image_size")
        size = _array(data, key, (2,), prefix)
    cameras = []
    for n in (1, 2):
        K = _array(data, f"K{n}", (3, 3), prefix)
        D = np.asarray(data.get(f"D{n}", []), dtype=np.float64).ravel()
        if D.size != 4:
            raise ValueError(f"{prefix}D{n}: expected the 4 coefficients of cv2.fisheye, got {D.size} (the "
                             "radial-tangential model of cv2.calibrateCamera is not a fisheye model)")
        cameras.append(_fisheye(f"{prefix}K{n}: ", size, K[0, 0], K[1, 1], K[0, 2], K[1, 2], D, fov))
    return cameras[0], cameras[1], _left_to_right(data, prefix)


def _left_to_right(data: dict, prefix: str) -> np.ndarray:
    """(4, 4) from R and T with x_right = R x_left + T."""
    T_right_left = np.eye(4)
    rotation_vector = np.size(data.get("R")) == 3  # as cv2.Rodrigues writes it
    R = _rodrigues(_array(data, "R", (3,), prefix)) if rotation_vector else _array(data, "R", (3, 3), prefix)
    T_right_left[:3, :3] = _rotation(R, f"{prefix}R")
    T_right_left[:3, 3] = _array(data, "T", (3,), prefix)
    return T_right_left


def _kalibr(data: dict, prefix: str, fov: float) -> tuple[CameraModel, CameraModel, np.ndarray]:
    cameras = []
    for n in (0, 1):
        cam = data.get(f"cam{n}")
        where = f"{prefix}cam{n}."
        if not isinstance(cam, dict):
            raise ValueError(f"{where[:-1]}: missing (a camchain of a stereo pair has cam0 and cam1)")
        model, distortion = cam.get("camera_model"), cam.get("distortion_model", "none")
        if model != "pinhole" or distortion not in ("equidistant", "none"):
            raise ValueError(f"{where}camera_model: {model}-{distortion} is not supported (pinhole-equi, the "
                             "cv2.fisheye model, or pinhole without distortion)")
        fu, fv, pu, pv = _array(cam, "intrinsics", (4,), where)
        k = _array(cam, "distortion_coeffs", (4,), where) if distortion == "equidistant" else None
        cameras.append(_fisheye(where, _array(cam, "resolution", (2,), where), fu, fv, pu, pv, k, fov))
    T = _array(data["cam1"], "T_cn_cnm1", (4, 4), f"{prefix}cam1.")
    T[:3, :3] = _rotation(T[:3, :3], f"{prefix}cam1.T_cn_cnm1")
    return cameras[0], cameras[1], T


def _rodrigues(vector: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(vector).as_matrix()


def _rotation(R: np.ndarray, where: str) -> np.ndarray:
    """R re-orthonormalised (calibration files print a few digits), or an error if it is
    not close to a rotation."""
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-3) or np.linalg.det(R) <= 0:
        raise ValueError(f"{where}: not a rotation matrix")
    u, _, vt = np.linalg.svd(R)
    return u @ vt
