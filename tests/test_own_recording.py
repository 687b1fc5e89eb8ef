"""Bringing one's own recording: a rig from a calibration tool's file, a TUM trajectory,
stereo frames, and the clip `rewind track` reads, made as the README shows."""

import json
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from body import skeleton
from body.cameras import EquidistantCamera, OCamCamera, StereoRig, load_rig
from body.clip import ClipError, load_clip, write_clip
from body.cameras.calibration_files import rescaled, rig_from_calibration
from body.keypoint_file import load_keypoints
from body.layouts import COCO17
from body.recording import RecordingError, camera_poses, make_clip, resample
from body.trajectory import TrajectoryError, load_tum
from cli.main import main as rewind_main

F = 128 / math.radians(95)  # a 190-degree equidistant lens on a 256 x 256 image
K = [[F, 0.0, 127.5], [0.0, F, 127.5], [0.0, 0.0, 1.0]]
D = [0.01, -0.002, 0.0, 0.0]


def _kalibr(path, baseline=0.11):
    cam = {"camera_model": "pinhole", "distortion_model": "equidistant", "intrinsics": [F, F, 127.5, 127.5],
           "distortion_coeffs": D, "resolution": [256, 256]}
    T = np.eye(4)
    T[0, 3] = -baseline  # cam0 coordinates -> cam1 coordinates: cam1 sits baseline to the right
    path.write_text(yaml.safe_dump({"cam0": cam, "cam1": {**cam, "T_cn_cnm1": T.tolist()}}))
    return path


def _opencv(path, R=np.eye(3), T=(-0.11, 0.0, 0.0)):
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in (("K1", K), ("D1", D), ("K2", K), ("D2", D), ("R", R), ("T", T)):
        storage.write(key, np.asarray(value, dtype=np.float64).reshape(-1, 1) if key[0] in "DT" else np.asarray(value))
    storage.write("image_width", 256)
    storage.write("image_height", 256)
    storage.release()
    return path


def test_kalibr_and_opencv_calibrations_make_the_same_rig(tmp_path):
    a = rig_from_calibration(_kalibr(tmp_path / "camchain.yaml"), math.radians(190))
    b = rig_from_calibration(_opencv(tmp_path / "stereo.yaml"), math.radians(190))
    assert a.to_dict() == b.to_dict()
    assert a.left == EquidistantCamera(256, 256, F, F, 127.5, 127.5, k=tuple(D), fov=math.radians(190))
    assert a.baseline == pytest.approx(0.11) and np.array(a.T_device_right)[0, 3] == pytest.approx(0.055)


def test_the_rig_keeps_the_calibrated_left_to_right_transform(tmp_path):
    R = Rotation.from_euler("xyz", [2.0, -5.0, 1.0], degrees=True).as_matrix()
    rig = rig_from_calibration(_opencv(tmp_path / "stereo.yaml", R, (-0.1, 0.004, 0.002)))
    T_right_left = np.linalg.inv(np.array(rig.T_device_right)) @ np.array(rig.T_device_left)
    assert np.allclose(T_right_left[:3, :3], R, atol=1e-9) and np.allclose(T_right_left[:3, 3], [-0.1, 0.004, 0.002])


def test_two_ocamcalib_files_and_their_extrinsics_make_a_rig(tmp_path, capsys):
    camera = OCamCamera.from_fov(256, 256, math.radians(190))
    camera.save(tmp_path / "left.json")
    camera.save(tmp_path / "right.json")
    (tmp_path / "extrinsics.json").write_text(json.dumps({"R": [0.0, 0.0, 0.0], "T": [-0.11, 0.0, 0.0]}))
    argv = ["rig", "make", str(tmp_path / "left.json"), str(tmp_path / "right.json"), "--out", str(tmp_path / "rig.json")]
    assert rewind_main([*argv, "--extrinsics", str(tmp_path / "extrinsics.json")]) == 0
    rig = load_rig(tmp_path / "rig.json")
    assert rig.left == camera and rig.baseline == pytest.approx(0.11)
    assert rewind_main(argv) == 2
    assert "go with --extrinsics" in capsys.readouterr().err


def test_a_calibration_of_neither_kind_names_what_it_expected(tmp_path):
    path = tmp_path / "calib.json"
    path.write_text(json.dumps({"camera_matrix": K}))
    with pytest.raises(ValueError, match="neither an OpenCV stereo calibration .* nor a Kalibr camchain"):
        rig_from_calibration(path)


def test_rescaled_intrinsics_follow_the_resized_image():
    camera = EquidistantCamera(256, 256, F, F, 127.5, 127.5, k=tuple(D), fov=math.radians(190),
                               image_circle_radius=128.0)
    half = rescaled(camera, 128, 128)
    points = np.array([[0.3, -0.2, 1.0], [-0.5, 0.4, 0.6]])
    uv, _ = camera.project(points)
    uv_half, _ = half.project(points)
    assert np.allclose(uv_half + 0.5, (uv + 0.5) / 2) and half.image_circle_radius == 64.0


def test_rig_make_writes_the_rig_rescaled_to_the_recorded_size(tmp_path, capsys):
    argv = ["rig", "make", str(_kalibr(tmp_path / "camchain.yaml")), "--out", str(tmp_path / "rig.json")]
    assert rewind_main([*argv, "--image-size", "128x128", "--json"]) == 0
    rig = json.loads(capsys.readouterr().out)
    assert rig == json.loads((tmp_path / "rig.json").read_text())
    assert (rig["left"]["width"], rig["left"]["fx"], rig["left"]["cx"]) == (128, pytest.approx(F / 2), 63.5)
    assert rewind_main([*argv, "--image-size", "128"]) == 2
    assert "--image-size 128: expected WIDTHxHEIGHT" in capsys.readouterr().err


def _tum(path, times, positions, rotations):
    lines = [f"{t:.9f} " + " ".join(f"{v:.9f}" for v in [*p, *r.as_quat()]) for t, p, r in
             zip(times, positions, rotations)]
    path.write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(lines) + "\n")
    return path


def test_a_trajectory_is_interpolated_between_its_poses(tmp_path):
    turn = Rotation.from_euler("z", [[0], [90]], degrees=True)
    trajectory = load_tum(_tum(tmp_path / "t.txt", [10.0, 10.1], [[0, 0, 1.6], [0.1, 0, 1.6]], turn))
    pose = trajectory.at(np.array([10.05]), max_gap=0.2)[0]
    assert np.allclose(pose[:3, 3], [0.05, 0, 1.6])
    assert np.allclose(pose[:3, :3], Rotation.from_euler("z", 45, degrees=True).as_matrix())


def test_times_outside_or_in_a_gap_of_the_trajectory_are_refused(tmp_path):
    still = [Rotation.identity()] * 3
    trajectory = load_tum(_tum(tmp_path / "t.txt", [0.0, 0.1, 1.0], np.zeros((3, 3)), still))
    with pytest.raises(TrajectoryError, match="outside the trajectory"):
        trajectory.at(np.array([1.5]), max_gap=0.2)
    with pytest.raises(TrajectoryError, match="0.900 s gap"):
        trajectory.at(np.array([0.5]), max_gap=0.2)


def test_a_malformed_trajectory_line_is_named(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("0.0 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 1\n")
    with pytest.raises(TrajectoryError, match=r"t.txt:2: expected 8 numbers"):
        load_tum(path)


def test_the_trajectory_of_the_left_camera_or_of_the_device_places_both_cameras(tmp_path):
    rig = rig_from_calibration(_kalibr(tmp_path / "camchain.yaml"))
    trajectory = load_tum(_tum(tmp_path / "t.txt", [0.0, 1.0], [[0, 0, 2.6]] * 2, [Rotation.identity()] * 2))
    left = camera_poses(trajectory, np.array([0.5]), rig, "left", max_gap=1.0, floor_z=1.0)[0]
    assert np.allclose(left[0][:3, 3], [0, 0, 1.6]) and np.allclose(left[1][:3, 3], [0.11, 0, 1.6])
    device = camera_poses(trajectory, np.array([0.5]), rig, "device", max_gap=1.0, floor_z=1.0)[0]
    assert np.allclose(device[0][:3, 3], [-0.055, 0, 1.6]) and np.allclose(device[1][:3, 3], [0.055, 0, 1.6])


def test_frames_are_resampled_to_the_clip_rate():
    sixty = np.arange(12) / 60
    assert resample(sixty, 30.0).tolist() == [0, 2, 4, 6, 8, 10]
    assert resample(np.arange(5) / 30, 30.0).tolist() == [0, 1, 2, 3, 4]


# A short recording written as a user would have it: frames named by their nanosecond
# timestamps, the left camera's trajectory at 100 Hz, looking down from 1.6 m.
START_NS = 1_700_000_000_000_000_000


def _recording(root, frames=6, size=(256, 256), fps=30.0, slam_starts_s=-0.05):
    for view in ("left", "right"):
        (root / view).mkdir(parents=True)
        for k in range(frames):
            image = np.full((size[1], size[0], 3), 40 + 10 * k, np.uint8)
            cv2.imwrite(str(root / view / f"{START_NS + round(k / fps * 1e9)}.png"), image)
    times = START_NS * 1e-9 + slam_starts_s + np.arange(0, frames / fps + 0.1, 0.01)
    down = Rotation.from_euler("x", -155, degrees=True)  # optical axis 65 degrees below the horizon
    positions = np.stack([0.3 * (times - times[0]), np.zeros_like(times), np.full_like(times, 1.6)], axis=1)
    _tum(root / "trajectory.txt", times, positions, [down] * len(times))
    _kalibr(root / "camchain.yaml")
    return root


def test_the_readme_flow_turns_a_recording_into_a_tracked_result(tmp_path, capsys, monkeypatch):
    """The commands of the README's "Your own recording", on files written here."""
    root = _recording(tmp_path)
    monkeypatch.chdir(root)
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme[readme.index("## Your own recording"):]
    flow = re.search(r"<!-- own-recording -->\n```bash\n(.*?)```", section, re.S).group(1)
    commands = [line.strip() for line in flow.replace("\\\n", " ").splitlines() if line.startswith("rewind")]
    assert [c.split()[:3] for c in commands] == [["rewind", "rig", "make"], ["rewind", "clip", "make"],
                                                 ["rewind", "track", "my-clip"]]
    for command in commands:
        assert rewind_main(command.split()[1:]) == 0, capsys.readouterr().err
    result = load_keypoints(root / "my-result.json")
    assert result.keypoints.shape == (6, 56, 3) and np.isfinite(result.keypoints).all()
    assert result.timestamps[0] == pytest.approx(START_NS * 1e-9) and result.fps == 30.0
    assert "warning" not in capsys.readouterr().err


def test_frames_before_the_trajectory_starts_are_left_out(tmp_path):
    root = _recording(tmp_path, slam_starts_s=0.05)
    summary = make_clip(root / "left", root / "right", load_tum(root / "trajectory.txt"),
                        rig_from_calibration(root / "camchain.yaml"), root / "clip", "left")
    assert summary["frames"] == 4 and summary["outside_trajectory"] == 2
    assert sorted(p.name for p in (root / "clip" / "left").iterdir()) == [f"00000{k}.png" for k in range(4)]


def test_frames_of_another_size_than_the_rig_are_refused_saying_what_to_do(tmp_path):
    root = _recording(tmp_path, size=(128, 128))
    rig = rig_from_calibration(root / "camchain.yaml")
    with pytest.raises(RecordingError, match=r"128x128 px, but the rig's left camera is calibrated at 256x256; "
                                             r"make the rig for this size \(rewind rig make CALIBRATION "
                                             r"--image-size 128x128\)"):
        make_clip(root / "left", root / "right", load_tum(root / "trajectory.txt"), rig, root / "clip", "left")


def test_a_recording_slower_than_the_clip_rate_is_refused(tmp_path):
    root = _recording(tmp_path, fps=15.0)
    with pytest.raises(RecordingError, match="15.0 frames per second, fewer than --fps 30; give --fps 15"):
        make_clip(root / "left", root / "right", load_tum(root / "trajectory.txt"),
                  rig_from_calibration(root / "camchain.yaml"), root / "clip", "left")


def test_a_trajectory_not_on_the_floor_is_warned_about(tmp_path):
    root = _recording(tmp_path)
    summary = make_clip(root / "left", root / "right", load_tum(root / "trajectory.txt"),
                        rig_from_calibration(root / "camchain.yaml"), root / "clip", "left", floor_z=1.6)
    assert len(summary["warnings"]) == 1 and "0.00 m above the floor" in summary["warnings"][0]


def _keypoint_clip(root, frames):
    """A clip of 3 frames whose keypoints2d.json holds `frames` (3 x 2 x K x 3) in another layout."""
    camera = EquidistantCamera.from_fov(256, 256, math.radians(190))
    write_clip(root, StereoRig.symmetric(camera, camera, 0.11), np.tile(np.eye(4), (3, 2, 1, 1)), 30.0)
    (root / "keypoints2d.json").write_text(json.dumps({"format": "rewind.keypoints2d/1", "views": ["left", "right"],
                                                      "frames": frames.tolist()}))
    return root


def test_keypoints2d_of_a_coco_detector_are_read_into_the_56(tmp_path):
    coco = np.zeros((3, 2, 17, 3))
    coco[..., COCO17.index("left_wrist"), :] = [100.0, 120.0, 0.9]
    coco[..., COCO17.index("left_ear"), :] = [50.0, 40.0, 0.8]
    coco[..., COCO17.index("right_ear"), :] = [70.0, 40.0, 0.6]
    clip = load_clip(_keypoint_clip(tmp_path, coco))
    kp = clip.keypoints2d
    assert kp.shape == (3, 2, 56, 3)
    assert kp[0, 0, skeleton.INDEX["left_wrist"]].tolist() == [100.0, 120.0, 0.9]
    assert np.allclose(kp[0, 0, skeleton.INDEX["head"]], [60.0, 40.0, 0.3])  # between the ears, half weight
    assert not kp[:, :, skeleton.INDEX["left_index_tip"]].any()  # not in COCO 17: not detected


def test_keypoints2d_in_no_known_layout_name_the_layouts(tmp_path):
    with pytest.raises(ClipError, match=r"layout: 20 keypoints match no supported layout; expected 56 \(rewind\)"):
        load_clip(_keypoint_clip(tmp_path, np.zeros((3, 2, 20, 3))))


def test_the_sample_clip_remade_from_its_videos_and_trajectory_has_its_poses(tmp_path):
    sample = Path(__file__).resolve().parents[1] / "samples" / "clip"
    original = load_clip(sample)
    lines = [f"{t:.9f} " + " ".join(f"{v:.12f}" for v in [*T[0, :3, 3], *Rotation.from_matrix(T[0, :3, :3]).as_quat()])
             for t, T in zip(original.timestamps, original.camera_poses)]
    (tmp_path / "trajectory.txt").write_text("\n".join(lines) + "\n")
    make_clip(sample / "left.mp4", sample / "right.mp4", load_tum(tmp_path / "trajectory.txt"), original.rig,
              tmp_path / "clip", "left")
    remade = load_clip(tmp_path / "clip")
    assert len(remade) == len(original) and np.allclose(remade.timestamps, original.timestamps)
    assert np.allclose(remade.camera_poses, original.camera_poses, atol=1e-6)
    assert np.array_equal(next(remade.frames("right")), next(original.frames("right")))
