"""Camera models (pinhole, equidistant/Kannala-Brandt fisheye, OCamCalib fisheye) and the
stereo rig. Pure math on top of `body.geometry`.

Conventions: metres; OpenCV camera frame (x right, y down, z forward); pixel (u, v) with
the origin at the centre of the top-left pixel. Functions accept torch tensors or numpy
arrays and return the type they were given.
"""

from body.cameras.base import CameraModel
from body.cameras.equidistant import EquidistantCamera
from body.cameras.ocam import OCamCamera, load_ocam_json
from body.cameras.pinhole import PinholeCamera
from body.cameras.registry import CAMERA_MODELS, camera_from_dict
from body.cameras.rig import RIG_FORMAT, StereoRig, load_rig, save_rig

__all__ = [
    "CAMERA_MODELS",
    "RIG_FORMAT",
    "CameraModel",
    "EquidistantCamera",
    "OCamCamera",
    "PinholeCamera",
    "StereoRig",
    "camera_from_dict",
    "load_ocam_json",
    "load_rig",
    "save_rig",
]
