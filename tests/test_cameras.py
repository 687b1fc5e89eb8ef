"""Tests of body.cameras: lens models, OCam files, the stereo rig, transforms."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from body.cameras import (
    CameraModel,
    EquidistantCamera,
    OCamCamera,
    PinholeCamera,
    StereoRig,
    camera_from_dict,
    load_ocam_json,
    load_rig,
    save_rig,
)
from body.geometry import apply_transform, invert_transform
from conftest import shared_data_dir

REAL_FILES = ("fisheye.calibration.json", "fisheye.calibration_01_12.json")


def egowholemocap_file(name: str) -> Path:
    path = shared_data_dir() / "cameras/egowholemocap" / name
    if not path.is_file():
        pytest.skip(f"real calibration absent: {path}")
    return path


def make_pinhole() -> PinholeCamera:
    return PinholeCamera(640, 480, fx=500.0, fy=510.0, cx=322.5, cy=237.5)


def make_equidistant() -> EquidistantCamera:
    # 200 degree lens whose image circle (500 px) clips the field before fov / 2 does
    return EquidistantCamera(1280, 1024, fx=300.0, fy=305.0, cx=641.3, cy=515.2,
                             k=(0.05, -0.01, 0.002, -0.0003), fov=math.radians(200),
                             image_circle_radius=500.0)


def make_open_equidistant() -> EquidistantCamera:
    # the same lens without an image circle: only fov / 2 and the image bounds limit it
    return dataclasses.replace(make_equidistant(), image_circle_radius=None)


def make_ocam() -> OCamCamera:
    # a default 200 degree model with an EgoWholeMocap-like affine
    return dataclasses.replace(OCamCamera.from_fov(1280, 1024, math.radians(200)),
                               affine=(0.99975, -2.2e-4, 3.3e-4))


MODELS = {"pinhole": make_pinhole, "equidistant": make_equidistant,
          "open_equidistant": make_open_equidistant, "ocam": make_ocam}


def pixel_grid(cam: CameraModel, step: float = 4.0) -> np.ndarray:
    """(M, 2) pixels covering the image, strictly inside its bounds."""
    u, v = np.meshgrid(np.arange(0.0, cam.width - 1, step) + 0.25, np.arange(0.0, cam.height - 1, step) + 0.25)
    return np.stack([u.ravel(), v.ravel()], axis=-1)


def sphere_directions(n: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # atan2 form: accurate for tiny angles, unlike arccos of the dot product
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1))


# --- round trips over the whole field of view ---------------------------------------


@pytest.mark.parametrize("name", MODELS)
def test_pixel_round_trip_over_whole_valid_image(name):
    cam = MODELS[name]()
    uv = pixel_grid(cam)
    rays, valid = cam.unproject(uv)
    assert valid.mean() > 0.5
    depth = np.random.default_rng(1).uniform(0.1, 20.0, size=(len(uv), 1))
    uv_back, valid_back = cam.project(rays * depth)
    error = np.abs(uv_back - uv)[valid].max() / max(cam.width, cam.height)
    assert error < 1e-6
    assert valid_back[valid].all()


@pytest.mark.parametrize("name", MODELS)
def test_ray_round_trip_over_whole_fov(name):
    cam = MODELS[name]()
    rays = sphere_directions(50_000)
    uv, valid = cam.project(rays * 3.0)
    back, valid_back = cam.unproject(uv)
    assert valid.sum() > 100
    assert angle_between(back, rays)[valid].max() < 1e-9
    assert valid_back[valid].all()
    assert np.allclose(np.linalg.norm(back, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("name", ["open_equidistant", "ocam"])
def test_fisheye_sees_beyond_180_degrees(name):
    cam = MODELS[name]()
    assert cam.fov == pytest.approx(math.radians(200), abs=1e-5)
    # 95 degrees off axis: behind the image plane (z < 0) yet inside fov / 2 = 100 degrees
    angle = math.radians(95)
    point = np.array([math.sin(angle), 0.0, math.cos(angle)]) * 0.5
    _, valid = cam.project(point)
    assert point[2] < 0 and valid


# --- validity masks -----------------------------------------------------------------


def test_pinhole_point_behind_camera_is_invalid():
    cam = make_pinhole()
    uv, valid = cam.project(np.array([[0.0, 0.0, 2.0], [0.0, 0.0, -2.0], [0.1, 0.0, -2.0]]))
    assert valid.tolist() == [True, False, False]
    assert np.isfinite(uv).all()


def test_pinhole_point_outside_image_is_invalid():
    cam = make_pinhole()
    # u = 500 * 1 / 1 + 322.5 = 822.5 > 639.5
    _, valid = cam.project(np.array([1.0, 0.0, 1.0]))
    assert not valid


@pytest.mark.parametrize("name", ["open_equidistant", "ocam"])
def test_fisheye_point_beyond_fov_is_invalid(name):
    cam = MODELS[name]()
    half = cam.fov / 2
    angles = np.array([half - 1e-3, half + 1e-3, math.pi])  # the last is straight behind
    points = np.stack([np.sin(angles), np.zeros(3), np.cos(angles)], axis=-1)
    uv, valid = cam.project(points)
    assert valid.tolist() == [True, False, False]
    assert np.isfinite(uv).all()


@pytest.mark.parametrize("name", ["equidistant", "ocam"])
def test_pixel_outside_image_circle_is_invalid(name):
    cam = MODELS[name]()
    radius = cam.image_circle_radius
    # to the right of the centre the circle ends inside the image (cx + radius < width)
    uv = np.array([[cam.cx + radius - 1.0, cam.cy], [cam.cx + radius + 1.0, cam.cy]])
    rays, valid = cam.unproject(uv)
    assert valid.tolist() == [True, False]
    assert np.isfinite(rays).all()


def test_pinhole_fov_spans_the_image_diagonal():
    cam = PinholeCamera(640, 480, fx=500.0, fy=500.0, cx=319.5, cy=239.5)
    assert cam.fov == pytest.approx(2 * math.atan(math.hypot(320, 240) / 500), abs=1e-12)


def test_equidistant_from_fov_puts_half_fov_on_the_image_circle():
    cam = EquidistantCamera.from_fov(1280, 1024, math.radians(190))
    angle = math.radians(95)
    uv, valid = cam.project(np.array([math.sin(angle), 0.0, math.cos(angle)]))
    assert valid
    assert uv == pytest.approx([639.5 + 512.0, 511.5], abs=1e-9)


def test_pixel_outside_image_is_invalid():
    cam = make_pinhole()
    _, valid = cam.unproject(np.array([[-0.5, -0.5], [639.5, 479.5], [-0.6, 10.0], [10.0, 479.6]]))
    assert valid.tolist() == [True, True, False, False]


def test_camera_centre_is_invalid_but_finite():
    for make in MODELS.values():
        uv, valid = make().project(np.zeros(3))
        assert not valid and np.isfinite(uv).all()


# --- equidistant vs OpenCV ------------------------------------------------------------


def points_in_front(n: int) -> np.ndarray:
    p = np.random.default_rng(2).normal(size=(n, 3))
    p[:, 2] = np.abs(p[:, 2]) + 0.05
    return p


def test_equidistant_project_matches_cv2_fisheye():
    cam = make_equidistant()
    points = points_in_front(2000)
    uv, _ = cam.project(points)
    expected, _ = cv2.fisheye.projectPoints(points[:, None, :], np.zeros(3), np.zeros(3), cam.K, cam.D)
    assert np.abs(uv - expected[:, 0]).max() < 1e-9


def test_equidistant_unproject_matches_cv2_undistort_points():
    # cv2's own solver stops converging past ~84 degrees with this distortion (its result
    # no longer reprojects to the pixel), so compare up to 80 degrees
    cam = make_equidistant()
    points = points_in_front(2000)
    angle = np.arctan2(np.linalg.norm(points[:, :2], axis=-1), points[:, 2])
    points = points[angle < math.radians(80)]
    uv, _ = cam.project(points)
    rays, _ = cam.unproject(uv)
    expected = cv2.fisheye.undistortPoints(uv[:, None, :], cam.K, cam.D)[:, 0]
    ours = rays[:, :2] / rays[:, 2:]
    relative = np.linalg.norm(ours - expected, axis=-1) / np.linalg.norm(expected, axis=-1)
    assert relative.max() < 1e-9


# --- OCam ----------------------------------------------------------------------------


def test_ocam_from_fov_is_equidistant():
    cam = OCamCamera.from_fov(1280, 1024, math.radians(190))
    assert cam.fov == pytest.approx(math.radians(190), abs=1e-5)
    assert (cam.cx, cam.cy, cam.image_circle_radius) == (639.5, 511.5, 512.0)
    assert cam.pol_c2w[1] == 0.0  # OCamCalib convention: no linear term
    # the angle grows linearly with the pixel radius: 95 degrees at 512 px
    uv = np.stack([cam.cx + np.linspace(0.0, 511.0, 50), np.full(50, cam.cy)], axis=-1)
    rays, valid = cam.unproject(uv)
    angle = np.arctan2(np.linalg.norm(rays[:, :2], axis=-1), rays[:, 2])
    assert valid.all()
    assert np.abs(angle - (uv[:, 0] - cam.cx) / 512.0 * math.radians(95)).max() < 1e-5


def test_ocam_from_fov_w2c_is_a_close_fit():
    cam = OCamCamera.from_fov(1280, 1024, math.radians(220))
    rays, valid = cam.unproject(pixel_grid(cam, step=8.0))
    exact, _ = cam.project(rays[valid])
    fitted, _ = cam.project_w2c(rays[valid])
    assert np.abs(fitted - exact).max() < 1e-3


def test_ocam_json_save_load_is_lossless(tmp_path):
    cam = dataclasses.replace(make_ocam(), extra={**make_ocam().extra, "vendor_note": {"lens": "x"}})
    cam.save(tmp_path / "calib.json")
    loaded = load_ocam_json(tmp_path / "calib.json")
    assert loaded == cam
    assert json.loads((tmp_path / "calib.json").read_text())["vendor_note"] == {"lens": "x"}


def test_ocam_json_error_names_the_field(tmp_path):
    data = make_ocam().to_ocam_json()
    data["polynomialC2W"] = "oops"
    (tmp_path / "calib.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"^calib\.json: polynomialC2W: expected a non-empty list"):
        load_ocam_json(tmp_path / "calib.json")


def test_ocam_project_gradient_matches_finite_differences():
    # project differentiates through Newton by the implicit-function step
    cam = make_ocam()
    points = torch.tensor([[0.3, -0.2, 1.0], [1.0, 0.5, -0.05], [0.01, 0.02, 2.0]],
                          dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda p: cam.project(p)[0], (points,))


# --- the real EgoWholeMocap calibration (realdata) -------------------------------------


@pytest.mark.realdata
def test_egowholemocap_calibration_loads():
    cam = load_ocam_json(egowholemocap_file("fisheye.calibration.json"))
    assert (cam.width, cam.height) == (1280, 1024)
    assert (cam.cx, cam.cy) == (6.597087109684564e02, 5.300556618148025e02)
    assert cam.image_circle_radius == 512.0
    assert math.degrees(cam.fov) == pytest.approx(190.685, abs=1e-3)


@pytest.mark.realdata
@pytest.mark.parametrize("name", REAL_FILES)
def test_egowholemocap_w2c_and_c2w_agree(name):
    """The file's world2cam polynomial inverts its cam2world polynomial.

    Measured over the image circle: fisheye.calibration.json 1.9e-5 px / 5.8e-8 rad,
    fisheye.calibration_01_12.json 4.8e-3 px / 1.6e-5 rad (0.0009 degrees) at worst.
    """
    cam = load_ocam_json(egowholemocap_file(name))
    uv = pixel_grid(cam, step=2.0)
    rays, valid = cam.unproject(uv)  # cam2world
    uv_w2c, _ = cam.project_w2c(rays[valid])  # world2cam
    rays_back, _ = cam.unproject(uv_w2c)
    assert np.linalg.norm(uv_w2c - uv[valid], axis=-1).max() < 1e-2
    assert angle_between(rays_back, rays[valid]).max() < 3e-5


@pytest.mark.realdata
@pytest.mark.parametrize("name", REAL_FILES)
def test_egowholemocap_exact_round_trip(name):
    cam = load_ocam_json(egowholemocap_file(name))
    uv = pixel_grid(cam, step=2.0)
    rays, valid = cam.unproject(uv)
    uv_back, valid_back = cam.project(rays * 2.5)
    assert np.abs(uv_back - uv)[valid].max() / cam.width < 1e-6
    assert valid_back[valid].all()


@pytest.mark.realdata
@pytest.mark.parametrize("name", REAL_FILES)
def test_egowholemocap_file_save_is_lossless(name, tmp_path):
    path = egowholemocap_file(name)
    load_ocam_json(path).save(tmp_path / name)
    original, saved = json.loads(path.read_text()), json.loads((tmp_path / name).read_text())
    assert saved == original
    assert list(saved) == list(original)


# --- dict forms and the rig ----------------------------------------------------------


@pytest.mark.parametrize("name", MODELS)
def test_camera_dict_round_trip(name):
    cam = MODELS[name]()
    assert camera_from_dict(json.loads(json.dumps(cam.to_dict()))) == cam


def make_rig() -> StereoRig:
    yaw = math.radians(10)  # cameras toed out, as on a headset
    T_left, T_right = np.eye(4), np.eye(4)
    T_left[:3, :3] = [[math.cos(yaw), 0, -math.sin(yaw)], [0, 1, 0], [math.sin(yaw), 0, math.cos(yaw)]]
    T_right[:3, :3] = T_left[:3, :3].T
    T_left[:3, 3], T_right[:3, 3] = [-0.06, 0.01, 0.0], [0.06, -0.01, 0.0]
    return StereoRig(make_ocam(), make_equidistant(), T_left, T_right)


def test_rig_json_round_trip(tmp_path):
    rig = make_rig()
    save_rig(rig, tmp_path / "rig.json")
    assert load_rig(tmp_path / "rig.json") == rig
    assert json.loads((tmp_path / "rig.json").read_text())["format"] == "rewind.rig/1"


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["left"].update(model="foo"),
         "rig.json: left.model: unknown camera model 'foo' (expected one of ocam, equidistant, pinhole)"),
        (lambda d: d.update(format="rewind.rig/0"), "rig.json: format: expected 'rewind.rig/1'"),
        (lambda d: d.pop("right"), "rig.json: right: missing"),
        (lambda d: d["right"].update(fx="abc"), "rig.json: right.fx: expected a finite number, got 'abc'"),
        (lambda d: d["right"].update(fov=7.0), "rig.json: right.fov: expected radians in (0, 2 pi)"),
        (lambda d: d["left"].update(size=[1280]), "rig.json: left.size: expected [width, height]"),
        (lambda d: d.update(T_device_left=[[1, 0, 0]]), "rig.json: T_device_left: expected a 4x4 matrix"),
        (lambda d: d["T_device_right"][0].__setitem__(0, 2.0), "rig.json: T_device_right: not a rigid transform"),
        (lambda d: d["T_device_right"][0].__setitem__(3, 0.1),
         "rig.json: T_device_left: the device origin must be the midpoint of the cameras"),
    ],
)
def test_malformed_rig_json_names_the_field(tmp_path, edit, message):
    data = make_rig().to_dict()
    edit(data)
    (tmp_path / "rig.json").write_text(json.dumps(data))
    with pytest.raises(ValueError) as info:
        load_rig(tmp_path / "rig.json")
    assert str(info.value).startswith(message)


def test_rig_baseline_and_camera_poses():
    assert StereoRig.symmetric(make_ocam(), make_ocam(), baseline=0.13).baseline == pytest.approx(0.13)
    rig = make_rig()
    assert rig.baseline == pytest.approx(math.hypot(0.12, 0.02), abs=1e-12)
    T_world_device = np.eye(4)
    T_world_device[:3, 3] = [1.0, 2.0, 1.6]
    poses = rig.camera_poses(T_world_device)
    assert poses.shape == (2, 4, 4)
    assert np.allclose(poses[0, :3, 3], [0.94, 2.01, 1.6])
    assert np.allclose(poses[1, :3, 3], [1.06, 1.99, 1.6])


def test_rig_project_world_matches_each_camera():
    rig = make_rig()
    T_world_device = np.eye(4)
    T_world_device[:3, 3] = [0.0, 0.0, 1.6]
    points_world = np.random.default_rng(3).normal(size=(100, 3)) * 0.5 + [0.0, 0.0, 2.5]
    poses = rig.camera_poses(T_world_device)
    uv, valid = rig.project_world(points_world, poses)
    assert uv.shape == (2, 100, 2) and valid.shape == (2, 100)
    for i, cam in enumerate(rig.cameras):
        points_cam = apply_transform(invert_transform(torch.as_tensor(poses[i])), torch.as_tensor(points_world)).numpy()
        uv_i, valid_i = cam.project(points_cam)
        assert np.allclose(uv[i], uv_i, atol=1e-9)
        assert (valid[i] == valid_i).all()
        assert valid_i.sum() > 50


# --- torch, batches, dtypes ------------------------------------------------------------


@pytest.mark.parametrize("name", MODELS)
def test_torch_gradients_flow_through_project(name):
    cam = MODELS[name]()
    points = torch.tensor([[0.2, -0.1, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, 0.0], [0.5, 0.3, 0.05]],
                          requires_grad=True)  # includes the optical axis and the camera centre
    uv, valid = cam.project(points)
    uv[valid].sum().backward()
    assert points.grad is not None and torch.isfinite(points.grad).all()
    assert points.grad[0].abs().sum() > 0


@pytest.mark.parametrize("name", MODELS)
def test_torch_batch_shapes_are_preserved(name):
    cam = MODELS[name]()
    points = torch.randn(2, 3, 5, 3, dtype=torch.float32) + torch.tensor([0.0, 0.0, 3.0])
    uv, valid = cam.project(points)
    assert uv.shape == (2, 3, 5, 2) and uv.dtype == torch.float32 and valid.shape == (2, 3, 5)
    rays, valid = cam.unproject(uv)
    assert rays.shape == (2, 3, 5, 3) and rays.dtype == torch.float32 and valid.dtype == torch.bool
    T_world_cam = torch.eye(4).expand(2, 3, 4, 4)
    uv_world, _ = cam.project_world(points, T_world_cam)
    assert torch.allclose(uv_world, cam.project(points)[0])


def test_rig_torch_batches():
    rig = make_rig()
    T_world_device = torch.eye(4, dtype=torch.float64).expand(4, 7, 4, 4)  # (B, T)
    points = torch.randn(4, 7, 56, 3, dtype=torch.float64) * 0.3 + torch.tensor([0.0, 0.5, 1.0],
                                                                                 dtype=torch.float64)
    uv, valid = rig.project_world(points, rig.camera_poses(T_world_device))
    assert uv.shape == (4, 7, 2, 56, 2) and valid.shape == (4, 7, 2, 56)


def test_numpy_in_numpy_out_keeps_float32():
    uv, valid = make_ocam().project(np.array([[0.1, 0.2, 1.0]], dtype=np.float32))
    assert isinstance(uv, np.ndarray) and uv.dtype == np.float32 and valid.dtype == bool


def test_bad_input_shape_is_rejected():
    with pytest.raises(ValueError, match=r"points: expected shape \(\.\.\., 3\), got \(4, 2\)"):
        make_pinhole().project(np.zeros((4, 2)))


