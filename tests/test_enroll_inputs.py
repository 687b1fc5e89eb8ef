"""Reading enrolment photos: keypoint layouts, sidecars, EXIF focal lengths, bad files."""

import json

import numpy as np
import pytest
from PIL import Image

from body import skeleton
from enroll.exemplars import most_diverse
from body.layouts import COCO_WHOLEBODY133, LAYOUTS, SAPIENS308, LayoutError, detect_layout
from enroll.photos import PhotoError, focal_from_exif, load_photo, photo_files


def _points(names):
    """Each keypoint at a position that encodes its index, score 1."""
    return np.array([[10.0 * i, 5.0 * i, 1.0] for i in range(len(names))])


@pytest.mark.parametrize("layout, count", [("rewind", 56), ("coco17", 17), ("coco_wholebody133", 133),
                                           ("sapiens308", 308)])
def test_each_layout_is_detected_from_its_keypoint_count(layout, count):
    assert detect_layout(count).name == layout


def test_an_unknown_count_names_the_supported_layouts():
    with pytest.raises(LayoutError, match="56 \\(rewind\\).*308 \\(sapiens308\\)"):
        detect_layout(42)


@pytest.mark.parametrize("names, layout", [(COCO_WHOLEBODY133, "coco_wholebody133"), (SAPIENS308, "sapiens308")])
def test_whole_body_layouts_put_every_finger_joint_in_its_place(names, layout):
    mapped = LAYOUTS[layout].to_rewind(_points(names))
    for name in skeleton.KEYPOINT_NAMES[16:]:
        assert mapped[skeleton.INDEX[name], 0] == 10.0 * names.index(name), name
    assert (mapped[:, 2] > 0).all()


def test_coco17_gives_no_fingers_and_weaker_approximate_head_and_neck():
    mapped = LAYOUTS["coco17"].to_rewind(_points(LAYOUTS["coco17"].names))
    assert (mapped[16:, 2] == 0).all() and (mapped[[12, 13], 2] == 1).all()
    assert mapped[skeleton.INDEX["head"], 2] == 0.5  # between the ears
    assert mapped[skeleton.INDEX["neck"], 0] == pytest.approx(10.0 * (5 + 6) / 2)


def _photo(folder, name="a.jpg", exif_focal_35mm=None, size=(200, 300)):
    image = Image.new("RGB", size, (120, 90, 60))
    exif = image.getexif()
    if exif_focal_35mm:
        exif.get_ifd(0x8769)[0xA405] = exif_focal_35mm
    image.save(folder / name, exif=exif)
    return folder / name


def _sidecar(photo, points):
    photo.with_suffix(".keypoints.json").write_text(json.dumps({"keypoints": points.tolist()}))


def test_the_focal_length_comes_from_exif_else_the_documented_default(tmp_path):
    a = _photo(tmp_path, "a.jpg", exif_focal_35mm=52)
    b = _photo(tmp_path, "b.jpg")
    for p in (a, b):
        _sidecar(p, _points(skeleton.KEYPOINT_NAMES))
    with_exif, without = load_photo(a), load_photo(b)
    diagonal = np.hypot(200, 300)
    assert with_exif.focal_source == "exif" and with_exif.focal_px == pytest.approx(52 * diagonal / np.hypot(36, 24))
    assert without.focal_source == "default" and without.focal_px == pytest.approx(28 * diagonal / np.hypot(36, 24))


def test_exif_focal_length_with_focal_plane_resolution_is_exact():
    class Exif(dict):
        def get_ifd(self, tag):
            return {0x920A: 4.0, 0xA20E: 1500.0, 0xA210: 3}

    assert focal_from_exif(Exif(), 480, 640) == pytest.approx(4.0 * 1500.0 / 10.0)


def test_the_largest_person_of_a_multi_person_sidecar_is_used(tmp_path):
    photo = _photo(tmp_path)
    small, large = _points(COCO_WHOLEBODY133) * [0.1, 0.1, 1], _points(COCO_WHOLEBODY133)
    photo.with_suffix(".keypoints.json").write_text(json.dumps({"people": [
        {"keypoints": small.ravel().tolist()}, {"keypoints": large.ravel().tolist()}]}))
    assert load_photo(photo).keypoints[skeleton.INDEX["left_knee"], 0] == 10.0 * 13


def test_a_coco_wholebody_annotation_reads_as_a_sidecar(tmp_path):
    photo = _photo(tmp_path)
    points = _points(COCO_WHOLEBODY133)
    annotation = {"keypoints": points[:17].ravel().tolist(), "foot_kpts": points[17:23].ravel().tolist(),
                  "face_kpts": points[23:91].ravel().tolist(), "lefthand_kpts": points[91:112].ravel().tolist(),
                  "righthand_kpts": points[112:].ravel().tolist()}
    photo.with_suffix(".keypoints.json").write_text(json.dumps(annotation))
    kp = load_photo(photo).keypoints
    assert kp[skeleton.INDEX["right_pinky_tip"], 0] == 10.0 * 132


def test_a_depth_map_must_match_the_photo(tmp_path):
    photo = _photo(tmp_path)
    _sidecar(photo, _points(skeleton.KEYPOINT_NAMES))
    np.save(tmp_path / "a.depth.npy", np.ones((10, 10), np.float32))
    with pytest.raises(PhotoError, match="a.depth.npy: depth map is \\(10, 10\\)"):
        load_photo(photo)


@pytest.mark.parametrize("problem, message", [
    ("no sidecar", "a.jpg: no keypoints; put a.keypoints.json beside it"),
    ("corrupt image", "a.jpg: not a readable image"),
    ("no person", "a.keypoints.json: fewer than 6 keypoints with a score"),
    ("bad json", "a.keypoints.json: not a readable keypoint file"),
])
def test_unusable_photos_get_an_error_naming_the_file(tmp_path, problem, message):
    photo = _photo(tmp_path)
    if problem == "corrupt image":
        photo.write_bytes(photo.read_bytes()[:40])
    if problem != "no sidecar":
        _sidecar(photo, _points(skeleton.KEYPOINT_NAMES) * [1, 1, 0])
    if problem in ("corrupt image",):
        _sidecar(photo, _points(skeleton.KEYPOINT_NAMES))
    if problem == "bad json":
        photo.with_suffix(".keypoints.json").write_text("{not json")
    with pytest.raises(PhotoError, match=message):
        load_photo(photo, keypoints="sidecars")


def test_a_folder_without_photos_is_an_error(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(PhotoError, match="no photos found"):
        photo_files(tmp_path)


def test_the_most_diverse_exemplars_skip_near_duplicates():
    rng = np.random.default_rng(0)
    distinct = rng.normal(size=(10, 56, 3))
    poses = np.concatenate([distinct, distinct[:5] + 1e-3])  # five near-copies
    chosen = most_diverse(poses, 10)
    assert len(chosen) == 10 and len({i % 10 for i in chosen}) == 10
    assert list(most_diverse(poses[:7], 10)) == list(range(7))
