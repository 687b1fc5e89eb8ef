"""`rewind synth photos`: enrolment photos with ground truth and sidecars."""

import json

import cv2
import numpy as np
import pytest

from cli.main import main as rewind_main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def photos(anny_body, tmp_path_factory):
    out = tmp_path_factory.mktemp("photos") / "p"
    argv = ["synth", "photos", "--out", str(out), "--identity-seed", "2", "--sidecars", "--noise-px", "3"]
    assert rewind_main(argv) == 0
    return out


def test_ten_photos_show_the_whole_body(photos):
    gt = json.loads((photos / "gt.json").read_text())
    assert len(gt["photos"]) == 10 and len(gt["identity"]["exemplars"]["poses"]) == 10
    for record in gt["photos"]:
        image = cv2.imread(str(photos / record["file"]))
        h, w = image.shape[:2]
        uv = np.asarray(record["keypoints2d"])[:16, :2]
        assert ((uv >= 0) & (uv < [w, h])).all(), "every body keypoint is inside the frame"


def test_photos_vary_in_camera_distance_and_focal_length(photos):
    cameras = [p["camera"] for p in json.loads((photos / "gt.json").read_text())["photos"]]
    focal = [c["fx"] for c in cameras]
    distance = [np.linalg.norm(np.asarray(c["T_world_cam"])[:2, 3]) for c in cameras]
    assert np.ptp(focal) > 50 and np.ptp(distance) > 0.3


def test_sidecars_hold_noisy_keypoints_and_the_persons_depth(photos):
    gt = json.loads((photos / "gt.json").read_text())
    errors = []
    for record in gt["photos"]:
        name = record["file"].removesuffix(".jpg")
        side = json.loads((photos / f"{name}.keypoints.json").read_text())
        assert side["format"] == "rewind.photo-keypoints/1" and len(side["names"]) == 56
        kp = np.asarray(side["keypoints"])
        truth = np.asarray(record["keypoints2d"])
        errors.append(np.linalg.norm(kp[:, :2] - truth[:, :2], axis=-1))
        assert ((kp[:, 2] > 0) == (truth[:, 2] > 0)).all(), "hidden keypoints score 0"
        depth = np.load(photos / f"{name}.depth.npy")
        person = np.isfinite(depth)
        assert 0.02 < person.mean() < 0.6
        # up to scale and shift, it is the depth along the optical axis: at the visible
        # keypoints it follows their camera z (they lie a few cm inside the surface)
        T = np.asarray(record["camera"]["T_world_cam"])
        z = ((np.asarray(record["keypoints3d"]) - T[:3, 3]) @ T[:3, :3])[:, 2]
        u, v = np.round(truth[:, :2]).astype(int).T
        seen = (truth[:, 2] > 0) & (u >= 0) & (u < depth.shape[1]) & (v >= 0) & (v < depth.shape[0])
        sampled = depth[v[seen], u[seen]]
        ok = np.isfinite(sampled)
        assert np.corrcoef(sampled[ok], z[seen][ok])[0, 1] > 0.9
    # 2D Gaussian noise of 3 px per axis: mean distance 3 * sqrt(pi / 2)
    assert np.mean(errors) == pytest.approx(3 * np.sqrt(np.pi / 2), rel=0.15)
