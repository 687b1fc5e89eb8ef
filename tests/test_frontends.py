"""The shipped image front-ends end to end: tracking a rendered clip from its images and
enrolling from synthetic photos without sidecar files."""

import json
import shutil

import cv2
import numpy as np
import pytest
import torch

from body import skeleton
from body.keypoint_file import load_keypoints
from cli.enroll_cmd import main as enroll_main
from cli.main import main as rewind_main
from enroll import frontends
from body.clip import load_clip
from tests.conftest import REPO

pytestmark = pytest.mark.slow
SAMPLE_CLIP = REPO / "samples" / "clip"


@pytest.fixture(scope="module")
def image_clip(tmp_path_factory):
    """The sample clip without its keypoints2d.json: images, poses and ground truth."""
    folder = tmp_path_factory.mktemp("clip") / "clip"
    shutil.copytree(SAMPLE_CLIP, folder)
    (folder / "keypoints2d.json").unlink()
    return folder


def test_a_rendered_clip_is_tracked_from_its_images(image_clip, tmp_path, capsys):
    out = tmp_path / "result.json"
    assert rewind_main(["track", str(image_clip), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["input"] == "images" and summary["frames"] == 150
    tracked, truth = load_keypoints(out).keypoints, load_clip(image_clip).gt.keypoints
    assert np.isfinite(tracked).all()
    body_error = np.linalg.norm(tracked[:, :16] - truth[:, :16], axis=-1).mean()
    assert body_error < 0.15, f"{1000 * body_error:.0f} mm"  # tracked, not a guess (a standing pose is ~300 mm off)
    heights = tracked[:, skeleton.INDEX["head"], 2] - tracked[:, list(skeleton.FEET), 2].min(axis=1)
    assert 1.2 < np.median(heights) < 2.0


def test_the_front_end_finds_the_keypoints_in_the_views(image_clip):
    from tracker.pipeline import clip_detections

    clip = load_clip(image_clip)
    detections, source = clip_detections(clip)
    sample = load_clip(SAMPLE_CLIP).keypoints2d  # the simulated detector: truth + about 1 px noise
    clear = sample[..., :16, 2] > 0.8  # body keypoints it saw clearly (in view, not hidden)
    found = detections[..., :16, 2] > 0
    error = np.linalg.norm(detections[..., :16, :2] - sample[..., :16, :2], axis=-1)
    assert source == "images" and detections.shape == (150, 2, 56, 3)
    assert found[clear].mean() > 0.75  # the shoulders and elbows at the rim of the image circle are hard
    assert np.median(error[clear & found]) < 6.0  # rig pixels, 256 x 256 fisheye views


def test_tracking_from_keypoints_a_clip_has_none_of_is_an_error(image_clip, tmp_path, capsys):
    assert rewind_main(["track", str(image_clip), "--out", str(tmp_path / "r.json"), "--input", "keypoints"]) == 2
    assert "no keypoints2d.json" in capsys.readouterr().err


def test_images_of_another_size_than_the_rig_are_refused(image_clip, tmp_path, capsys):
    clip = tmp_path / "small"
    shutil.copytree(image_clip, clip)
    for view in ("left", "right"):
        capture = cv2.VideoCapture(str(clip / f"{view}.mp4"))
        (clip / f"{view}.mp4").unlink()
        (clip / view).mkdir()
        k = 0
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            cv2.imwrite(str(clip / view / f"{k:04d}.png"), cv2.resize(frame, (128, 128)))
            k += 1
    assert rewind_main(["track", str(clip), "--out", str(tmp_path / "r.json")]) == 2
    assert "left images are 128x128 px, but the rig's left camera is 256x256" in capsys.readouterr().err


@pytest.fixture(scope="module")
def bare_photos(tmp_path_factory, anny_body):
    """Synthetic enrolment photos of identity 100001 without any sidecar file."""
    folder = tmp_path_factory.mktemp("bare") / "me"
    assert rewind_main(["synth", "photos", "--out", str(folder), "--identity-seed", "100001"]) == 0
    assert not list(folder.glob("*.keypoints.json"))
    return folder


@pytest.mark.skipif(not frontends.available("mediapipe"), reason="mediapipe is not installed")
def test_the_default_front_end_feeds_a_complete_enrolment_without_sidecars(bare_photos, anny_body):
    from dataclasses import replace

    from body.geometry import procrustes_align
    from body.identity import IdentityPrior, canonicalize
    from enroll.enrol import enrol
    from enroll.evaluation import score
    from enroll.fit import FitConfig

    truth = IdentityPrior.from_dict(json.loads((bare_photos / "gt.json").read_text())["identity"])
    result = enrol(bare_photos, truth.height_m, anny_body, replace(FitConfig(), iterations=800), progress=False)
    assert result.summary["keypoints_from"] == ["mediapipe"] and result.identity.num_exemplars == 10
    assert result.summary["photos_with_3d_cue"] == 10
    scores = score(result, truth)
    # a fit that ignored the photos would score as the rest pose does
    rest = canonicalize(anny_body.rest_keypoints(torch.as_tensor([truth.shape]))[0].double())[None, :16]
    true = torch.as_tensor(truth.exemplars)[:, :16]
    rest_error = float((procrustes_align(rest.expand_as(true), true) - true).norm(dim=-1).mean() * 1000)
    # and near what photo-alone fits reach in the enrolment benchmark (53.7 mm,
    # benchmarks/results/enrolment_mediapipe.json), where the prior's mode pose scores 76-124
    assert scores["exemplar_pa_mpjpe_body_mm"] < min(55.0, 0.6 * rest_error), (scores, rest_error)


def test_the_photo_network_places_keypoints_on_the_person(bare_photos):
    from enroll.photo_frontend import PhotoFrontEnd

    gt = json.loads((bare_photos / "gt.json").read_text())["photos"][0]
    image = cv2.imread(str(bare_photos / gt["file"]))
    keypoints, _ = PhotoFrontEnd.load().estimate(image)
    truth = np.array(gt["keypoints2d"])
    box = np.ptp(truth[:, :2], axis=0).max()
    error = np.linalg.norm(keypoints[:, :2] - truth[:, :2], axis=-1) / box
    scored = keypoints[:, 2] > 0
    assert scored.sum() >= 30 and np.median(error[scored]) < 0.05  # mostly the hands, head, wrists and feet


def test_a_photo_without_a_person_is_refused_and_nothing_is_stored(tmp_path, capsys):
    folder = tmp_path / "empty"
    folder.mkdir()
    cv2.imwrite(str(folder / "wall.jpg"), np.full((480, 360, 3), 128, np.uint8))
    store = tmp_path / "store"
    assert enroll_main(["--photos", str(folder), "--height", "1.7", "--store", str(store)]) == 2
    assert "wall.jpg" in capsys.readouterr().err
    assert not store.exists() or not any(store.iterdir())
