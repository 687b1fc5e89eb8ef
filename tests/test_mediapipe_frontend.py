"""The MediaPipe photo front-end: its layout, its 3D landmarks' axes, finding the person,
and the 3D cue it lends to photos with sidecar keypoints."""

import json
import shutil

import cv2
import numpy as np
import pytest

from body import skeleton
from body.layouts import BLAZEPOSE33, LAYOUTS, MEDIAPIPE_HOLISTIC75, detect_layout
from enroll import frontends
from enroll.photos import load_photo, read_keypoints
from tests.conftest import REPO, shared_data_dir

SAMPLES = REPO / "samples" / "photos"
needs_mediapipe = pytest.mark.skipif(not frontends.available("mediapipe"), reason="mediapipe is not installed")


def test_the_holistic_layout_maps_blazepose_and_both_hands():
    points = np.array([[10.0 * i, 5.0 * i, 1.0] for i in range(75)])
    mapped = LAYOUTS["mediapipe_holistic75"].to_rewind(points)
    names = MEDIAPIPE_HOLISTIC75
    for name in ("left_shoulder", "right_knee", "left_ankle", "right_wrist"):
        assert mapped[skeleton.INDEX[name], 0] == 10.0 * BLAZEPOSE33.index(name)
    ears = (BLAZEPOSE33.index("left_ear") + BLAZEPOSE33.index("right_ear")) / 2
    assert mapped[skeleton.INDEX["head"], :] == pytest.approx([10 * ears, 5 * ears, 0.5])
    assert mapped[skeleton.INDEX["left_toe"], 0] == 10.0 * BLAZEPOSE33.index("left_foot_index")
    for name in skeleton.KEYPOINT_NAMES[16:]:
        assert mapped[skeleton.INDEX[name], 0] == 10.0 * names.index(name), name
    assert detect_layout(75).name == "mediapipe_holistic75"


def test_positions_map_like_keypoints_and_are_unknown_where_the_layout_has_none():
    positions = np.arange(17 * 3, dtype=float).reshape(17, 3)
    mapped = LAYOUTS["coco17"].positions_to_rewind(positions)
    assert mapped[skeleton.INDEX["left_knee"]] == pytest.approx(positions[13])
    assert np.isnan(mapped[skeleton.INDEX["left_toe"]]).all() and np.isnan(mapped[16:]).all()


@needs_mediapipe
def test_mediapipe_finds_the_person_of_a_photo_with_keypoints_3d_landmarks_and_a_mask():
    path = SAMPLES / "photo-00.jpg"
    found = frontends.estimate("mediapipe", cv2.imread(str(path)))
    truth = read_keypoints(SAMPLES / "photo-00.keypoints.json")
    body = list(skeleton.BODY)
    box = np.ptp(truth[body, :2], axis=0).max()
    error = np.linalg.norm(found.keypoints[body, :2] - truth[body, :2], axis=1) / box
    assert np.median(error) < 0.05
    assert np.isfinite(found.landmarks3d[body]).all() and np.isnan(found.landmarks3d[16:]).all()
    height = np.ptp(found.landmarks3d[body, 1])  # metres, y down
    assert 1.0 < height < 2.2
    u, v = truth[skeleton.INDEX["left_hip"], :2].round().astype(int)
    assert found.mask[v, u] and found.mask.mean() < 0.5


@needs_mediapipe
def test_mediapipe_finds_no_one_in_an_empty_photo():
    with pytest.raises(frontends.NoPersonError):
        frontends.estimate("mediapipe", np.full((480, 640, 3), 90, np.uint8))


@needs_mediapipe
def test_a_photo_without_sidecars_takes_the_default_front_end_and_its_3d_cue(tmp_path):
    shutil.copy(SAMPLES / "photo-03.jpg", tmp_path / "a.jpg")
    photo = load_photo(tmp_path / "a.jpg")
    assert photo.keypoint_source == "mediapipe" and photo.landmarks3d is not None
    assert photo.mask.shape == (photo.height, photo.width)


@needs_mediapipe
def test_sidecar_keypoints_take_mediapipe_s_3d_cue_only_for_the_same_person(tmp_path):
    shutil.copy(SAMPLES / "photo-03.jpg", tmp_path / "a.jpg")
    sidecar = json.loads((SAMPLES / "photo-03.keypoints.json").read_text())
    (tmp_path / "a.keypoints.json").write_text(json.dumps(sidecar))
    photo = load_photo(tmp_path / "a.jpg")
    assert photo.keypoint_source == "sidecar" and photo.landmarks3d is not None
    assert load_photo(tmp_path / "a.jpg", cue="none").landmarks3d is None
    # the sidecar's person moved far away: MediaPipe's person is someone else
    points = np.asarray(sidecar["keypoints"], dtype=float).reshape(-1, 3)
    points[:, 0] += 300
    (tmp_path / "a.keypoints.json").write_text(json.dumps({"keypoints": points.tolist()}))
    assert load_photo(tmp_path / "a.jpg", cue="mediapipe").landmarks3d is None


@needs_mediapipe
def test_the_auto_cue_is_mediapipe_s_where_it_gives_one_else_the_lifter_s(tmp_path):
    from enroll.lifter import BODY

    shutil.copy(SAMPLES / "photo-03.jpg", tmp_path / "a.jpg")
    sidecar = json.loads((SAMPLES / "photo-03.keypoints.json").read_text())
    (tmp_path / "a.keypoints.json").write_text(json.dumps(sidecar))
    auto = load_photo(tmp_path / "a.jpg").landmarks3d
    assert np.array_equal(auto, load_photo(tmp_path / "a.jpg", cue="mediapipe").landmarks3d, equal_nan=True)
    points = np.asarray(sidecar["keypoints"], dtype=float).reshape(-1, 3)
    points[:, 0] += 300  # someone else than MediaPipe's person
    (tmp_path / "a.keypoints.json").write_text(json.dumps({"keypoints": points.tolist()}))
    fallback = load_photo(tmp_path / "a.jpg").landmarks3d
    assert np.isfinite(fallback[list(BODY)]).all()
    assert np.array_equal(fallback, load_photo(tmp_path / "a.jpg", cue="lifter").landmarks3d, equal_nan=True)


@needs_mediapipe
def test_the_both_cue_is_the_mean_of_mediapipe_s_and_the_lifter_s(tmp_path):
    from enroll.cues import mean_cue

    shutil.copy(SAMPLES / "photo-03.jpg", tmp_path / "a.jpg")
    (tmp_path / "a.keypoints.json").write_text((SAMPLES / "photo-03.keypoints.json").read_text())
    cues = [load_photo(tmp_path / "a.jpg", cue=c).landmarks3d for c in ("mediapipe", "lifter", "both")]
    assert not np.allclose(cues[0], cues[1], equal_nan=True)
    assert np.allclose(cues[2], mean_cue(cues[:2]), equal_nan=True)


@needs_mediapipe
@pytest.mark.realdata
def test_mediapipe_finds_the_person_on_every_real_photo_with_3d_truth():
    from benchmarks.enrolment_real import LIMBS, OURS, mpi_photos

    folder = shared_data_dir() / "photos" / "mpi_inf_3dhp"
    if not folder.is_dir():
        pytest.skip(f"real data absent: {folder} (set REWIND_DATA)")
    for item in mpi_photos(folder):
        found = frontends.estimate("mediapipe", cv2.imread(str(folder / item["image"])), item["focal_px"])
        true = item["part"][list(LIMBS), :2]
        error = np.linalg.norm(found.keypoints[OURS, :2] - true, axis=1) / np.ptp(true, axis=0).max()
        assert np.median(error) < 0.1, item["image"]
