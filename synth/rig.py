"""The head-mounted stereo fisheye rig of the synthetic world, and its per-frame poses.

Two down-facing fisheye cameras sit in front of the forehead, `baseline` apart, pitched
down so that the whole body is in view (as in EgoCap, UnrealEgo and EgoWholeMocap). The
device follows the head; the poses a tracker sees may carry SLAM-like noise.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from body.cameras import OCamCamera, StereoRig, load_ocam_json, load_rig


@dataclass(frozen=True)
class RigConfig:
    width: int = 256
    height: int = 256
    fov_deg: float = 190.0
    baseline_m: float = 0.11
    # the device centre relative to the head joint (the skull base), in the head's rest
    # axes: about 8 cm in front of the forehead, so the wearer's face fills little of the view
    forward_m: float = 0.22
    up_m: float = 0.06
    pitch_down_deg: float = 65.0  # optical axes below the horizontal


def default_rig(config: RigConfig = RigConfig()) -> StereoRig:
    camera = OCamCamera.from_fov(config.width, config.height, math.radians(config.fov_deg))
    return StereoRig.symmetric(camera, camera, config.baseline_m)


def rig_from_file(path: str | Path, baseline_m: float = RigConfig.baseline_m) -> StereoRig:
    """A rig from a `rewind.rig/1` file, or a pair of cameras `baseline_m` apart from one
    OCamCalib calibration (the UnrealEgo / EgoWholeMocap layout)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read a rig or calibration ({e})") from None
    if isinstance(data, dict) and str(data.get("format", "")).startswith("rewind.rig/"):
        return load_rig(path)
    camera = load_ocam_json(path)
    return StereoRig.symmetric(camera, camera, baseline_m)


def head_to_device(config: RigConfig = RigConfig()) -> np.ndarray:
    """(4, 4) device pose in the head frame. Device axes are camera axes: x to the
    wearer's right, z the optical axis, down and forward."""
    p = math.radians(config.pitch_down_deg)
    x = np.array([-1.0, 0.0, 0.0])
    z = np.array([0.0, -math.cos(p), -math.sin(p)])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = [0.0, -config.forward_m, config.up_m]
    return T


def device_poses(head_poses: np.ndarray, config: RigConfig = RigConfig()) -> np.ndarray:
    """(T, 4, 4) head poses (world) -> (T, 4, 4) device-to-world poses."""
    return head_poses @ head_to_device(config)


@dataclass(frozen=True)
class PoseNoise:
    """SLAM-like error of tracked device poses: a slow random-walk drift plus jitter."""

    drift_m_per_s: float = 0.004
    drift_deg_per_s: float = 0.1
    jitter_m: float = 0.001
    jitter_deg: float = 0.1

    def apply(self, poses: np.ndarray, fps: float, rng: np.random.Generator) -> np.ndarray:
        from scipy.spatial.transform import Rotation

        n = len(poses)
        step = 1.0 / math.sqrt(fps)  # random-walk increments give a drift that grows as sqrt(t)
        t_err = np.cumsum(rng.normal(scale=self.drift_m_per_s * step, size=(n, 3)), axis=0)
        r_err = np.cumsum(rng.normal(scale=math.radians(self.drift_deg_per_s) * step, size=(n, 3)), axis=0)
        t_err += rng.normal(scale=self.jitter_m, size=(n, 3))
        r_err += rng.normal(scale=math.radians(self.jitter_deg), size=(n, 3))
        noisy = poses.copy()
        noisy[:, :3, :3] = Rotation.from_rotvec(r_err).as_matrix() @ poses[:, :3, :3]
        noisy[:, :3, 3] += t_err
        return noisy
