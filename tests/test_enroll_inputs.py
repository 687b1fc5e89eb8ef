"""Reading enrolment photos: keypoint layouts, sidecars, EXIF focal lengths, bad files."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from body import skeleton
from body.identity import HEIGHT_RANGE_M, IdentityError, IdentityPrior
from body.layouts import COCO_WHOLEBODY133, LAYOUTS, SAPIENS308, LayoutError, detect_layout
from cli.enroll_cmd import main as enroll_main
from enroll.enrol import EnrolmentError, check_height, load_usable
from enroll.exemplars import choose_exemplars, most_diverse, outliers
from enroll.photos import PhotoError, decode_photo, focal_from_exif, load_photo, photo_files
from tests.conftest import REPO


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


def _photo(folder, name="a.jpg", exif_focal_35mm=None, size=(200, 300), orientation=None):
    image = Image.new("RGB", size, (120, 90, 60))
    image.paste((255, 0, 0), (0, 0, 20, 20))  # a red corner, top left as stored
    exif = image.getexif()
    if exif_focal_35mm:
        exif.get_ifd(0x8769)[0xA405] = exif_focal_35mm
    if orientation:
        exif[0x0112] = orientation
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


def test_the_35mm_equivalent_is_preferred_to_the_focal_plane_resolution_which_a_resize_breaks():
    class Exif(dict):
        def get_ifd(self, tag):  # a photo resized from 6000 px wide, which the focal plane tags still describe
            return {0x920A: 4.0, 0xA20E: 1500.0, 0xA210: 3, 0xA405: 26}

    assert focal_from_exif(Exif(), 480, 640) == pytest.approx(26 * 800 / np.hypot(36, 24))


def test_exif_orientation_applies_to_the_size_the_intrinsics_and_the_sidecars(tmp_path):
    # stored 300 x 200, shown rotated a quarter turn (orientation 6): displayed 200 wide, 300 high
    photo = _photo(tmp_path, size=(300, 200), orientation=6)
    _sidecar(photo, _points(skeleton.KEYPOINT_NAMES))
    np.save(tmp_path / "a.depth.npy", np.arange(300 * 200, dtype=np.float32).reshape(300, 200))  # H x W as displayed
    loaded = load_photo(photo)
    assert (loaded.width, loaded.height) == (200, 300)
    assert loaded.intrinsics[2:] == (99.5, 149.5)
    assert loaded.depth.shape == (300, 200)


def test_decoded_pixels_are_as_displayed(tmp_path):
    width, height, _, pixels = decode_photo(_photo(tmp_path, size=(300, 200), orientation=6), 10**6)
    assert (width, height) == (200, 300) and pixels.shape == (300, 200, 3)
    red = np.argwhere((pixels[:, :, 2] > 200) & (pixels[:, :, 0] < 60)).mean(0)
    assert red[0] < 20 and red[1] > 180  # the stored top-left corner is shown top right


def _usable_and_bad(folder, usable=3):
    for k in range(usable):
        _sidecar(_photo(folder, f"good-{k}.jpg"), _points(skeleton.KEYPOINT_NAMES))
    corrupt = _photo(folder, "corrupt.jpg")
    corrupt.write_bytes(corrupt.read_bytes()[:40])
    _sidecar(corrupt, _points(skeleton.KEYPOINT_NAMES))
    _sidecar(_photo(folder, "nobody.jpg"), _points(skeleton.KEYPOINT_NAMES) * [1, 1, 0])  # no person found
    return photo_files(folder)


def test_unusable_photos_are_skipped_with_a_warning_naming_them(tmp_path, caplog):
    loaded, skipped = load_usable(_usable_and_bad(tmp_path), "auto", min_photos=3)
    assert [p.path.name for p in loaded] == ["good-0.jpg", "good-1.jpg", "good-2.jpg"]
    assert [m.split(":")[0] for m in skipped] == ["corrupt.jpg", "nobody.jpg"]
    assert "nobody.keypoints.json: fewer than 6 keypoints" in skipped[1]
    assert "corrupt.jpg: not a readable image" in caplog.text and "skipped" in caplog.text


def test_enrolment_fails_only_when_fewer_usable_photos_than_its_minimum_remain(tmp_path):
    paths = _usable_and_bad(tmp_path, usable=2)
    with pytest.raises(EnrolmentError, match="2 usable photos of 4, at least 3 needed; corrupt.jpg: not a readable"):
        load_usable(paths, "auto", min_photos=3)
    assert len(load_usable(paths, "auto", min_photos=2)[0]) == 2


def test_enroll_below_its_minimum_exits_with_the_reasons_and_no_traceback(tmp_path, capsys):
    _usable_and_bad(tmp_path, usable=2)
    store = tmp_path / "store"
    assert enroll_main(["--photos", str(tmp_path), "--height", "1.7", "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert "enroll: error: 2 usable photos of 4, at least 3 needed" in err and "nobody.jpg" in err
    assert "Traceback" not in err and not store.exists()
    assert enroll_main(["--photos", str(tmp_path), "--height", "1.7", "--min-photos", "0"]) == 2
    assert "--min-photos 0: expected a positive number" in capsys.readouterr().err


def test_enroll_lists_the_skipped_photos_in_its_json_and_its_summary(tmp_path, capsys):
    (tmp_path / "in").mkdir()
    _usable_and_bad(tmp_path / "in")
    argv = ["--photos", str(tmp_path / "in"), "--height", "1.7", "--store", str(tmp_path / "store"),
            "--iterations", "2"]
    assert enroll_main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["photos_used"] == 3 and [m.split(":")[0] for m in out["skipped_photos"]] == ["corrupt.jpg", "nobody.jpg"]
    assert any(w.startswith("corrupt.jpg: not a readable image") and w.endswith("skipped") for w in out["warnings"])
    assert enroll_main(argv) == 0
    text = capsys.readouterr().out
    assert "3 photos (2 skipped)" in text and "warning: nobody.jpg: " in text


def test_enroll_piped_into_head_prints_no_traceback():
    # a reader that stops early (`enroll ... | head -1`): the rest of the output is dropped quietly
    script = ("import sys, cli.enroll_cmd as c; c.run = lambda args: [print('line') for _ in range(10**5)] and 0; "
              "sys.exit(c.main(['--photos', '.', '--height', '1.7']))")
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             cwd=REPO)
    child.stdout.close()
    err = child.stderr.read().decode()
    assert child.wait(timeout=60) == 0 and "Traceback" not in err and "BrokenPipe" not in err


def test_one_height_range_holds_for_enrolment_and_profiles():
    lo, hi = HEIGHT_RANGE_M
    check_height(hi)
    with pytest.raises(EnrolmentError, match=f"between {lo} and {hi}"):
        check_height(hi + 0.05)
    exemplar = np.zeros((1, skeleton.NUM_KEYPOINTS, 3))
    exemplar[0, skeleton.INDEX["left_hip"], 0], exemplar[0, skeleton.INDEX["right_hip"], 0] = 0.1, -0.1
    bones = np.full(len(skeleton.BONES), 0.3)
    with pytest.raises(IdentityError, match="identity.height_m"):
        IdentityPrior(hi + 0.05, "anny", (), (), bones, exemplar)
    assert IdentityPrior(hi, "anny", (), (), bones, exemplar).height_m == hi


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


def test_a_photo_whose_fit_is_an_outlier_never_becomes_an_exemplar():
    rng = np.random.default_rng(1)
    poses = rng.normal(size=(12, 56, 3))
    residual = np.full(12, 3.0) + rng.uniform(0, 0.5, 12)
    distance = np.full(12, 0.8) + rng.uniform(0, 0.1, 12)
    residual[4] = 40.0  # a fit that missed the photo
    distance[7] = 6.0  # a fit far from any human pose
    chosen, left_out = choose_exemplars(poses, residual, distance, 10)
    assert list(left_out) == [4, 7]
    assert list(chosen) == [0, 1, 2, 3, 5, 6, 8, 9, 10, 11]


def test_near_equal_fits_are_no_outliers():
    assert not outliers(np.array([2.0, 2.01, 2.02, 2.0, 2.3])).any()
    assert list(outliers(np.array([2.0, 2.01, 2.02, 2.0, 9.0]))) == [False] * 4 + [True]


def test_farthest_point_selection_starts_from_the_most_typical_pose():
    rng = np.random.default_rng(2)
    poses = rng.normal(scale=0.05, size=(6, 56, 3))
    poses[3] += 5.0  # the pose farthest from the mean
    assert list(most_diverse(poses, 1)) != [3]
    typical = np.linalg.norm(poses[:, None] - poses[None], axis=-1).mean((1, 2)).argmin()
    assert list(most_diverse(poses, 1)) == [typical]


def test_the_most_diverse_exemplars_skip_near_duplicates():
    rng = np.random.default_rng(0)
    distinct = rng.normal(size=(10, 56, 3))
    poses = np.concatenate([distinct, distinct[:5] + 1e-3])  # five near-copies
    chosen = most_diverse(poses, 10)
    assert len(chosen) == 10 and len({i % 10 for i in chosen}) == 10
    assert list(most_diverse(poses[:7], 10)) == list(range(7))
