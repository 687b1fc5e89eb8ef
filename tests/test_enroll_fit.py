"""Enrolment on rendered photos of a synthetic identity, with its true 2D keypoints plus
3 px noise and its depth (under a random scale and shift) as sidecars."""

import json

import numpy as np
import pytest

from body.identity import IdentityPrior
from cli.enroll_cmd import main as enroll_main
from cli.main import main as rewind_main
from enroll.enrol import enrol
from enroll.evaluation import score
from synth.photos import read_photo_truth

pytestmark = pytest.mark.slow
IDENTITY = 100001


@pytest.fixture(scope="module")
def photos(enrolment_photos):
    return enrolment_photos


@pytest.fixture(scope="module")
def truth(photos):
    return read_photo_truth(photos)


def _ignoring_the_photos(body, truth: IdentityPrior) -> tuple[float, float]:
    """What a fit that ignored the photos would score: the rest pose's exemplar PA-MPJPE
    (mm, all 56 keypoints) and the bone-length error of the given height's mean-shape
    body (mm)."""
    import torch

    from body.geometry import procrustes_align
    from body.identity import canonicalize

    true = torch.as_tensor(truth.exemplars)
    rest = canonicalize(body.rest_keypoints(torch.as_tensor([truth.shape]))[0].double()).expand_as(true)
    pose = float((procrustes_align(rest, true) - true).norm(dim=-1).mean() * 1000)
    with torch.no_grad():
        bones = body.bone_lengths(body.shape_for_height(truth.height_m, body.default_shape()))[0].double().numpy()
    return pose, float(np.abs(bones - truth.bone_lengths).mean() * 1000)


def test_enrolment_recovers_the_poses_height_and_bones(photos, truth, anny_body):
    result = enrol(photos, truth.height_m, anny_body, progress=False)
    s = score(result, truth)
    rest_pose, height_only_bones = _ignoring_the_photos(anny_body, truth)
    assert s["exemplar_pa_mpjpe_mm"] <= min(45.0, 0.5 * rest_pose), (s, rest_pose)
    assert s["bone_length_error_mm"] < height_only_bones, (s, height_only_bones)
    assert s["height_error_mm"] <= 10.0, s
    assert result.identity.num_exemplars == 10 and result.summary["focal_length_from"] == ["exif"]


def test_enroll_stores_a_profile_and_reports_it_as_json(photos, tmp_path, capsys):
    store, report = tmp_path / "store", tmp_path / "report.png"
    argv = ["--photos", str(photos), "--height", "1.79", "--name", "sam", "--store", str(store),
            "--iterations", "20", "--report", str(report), "--json"]
    assert enroll_main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["height_m"] == 1.79 and out["num_exemplars"] == 10 and np.array(out["exemplars"]).shape == (10, 56, 3)
    assert out["seconds"] > 0 and report.stat().st_size > 10_000
    assert [p.name for p in (store / out["id"]).iterdir()] == ["profile.json"]  # no photos kept
    assert rewind_main(["profiles", "list", "--store", str(store), "--json"]) == 0
    assert [p["id"] for p in json.loads(capsys.readouterr().out)] == [out["id"]]
    assert rewind_main(["profiles", "show", out["id"], "--store", str(store), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "sam"
    assert rewind_main(["profiles", "delete", out["id"], "--store", str(store)]) == 0
    assert rewind_main(["profiles", "show", out["id"], "--store", str(store)]) == 2
    assert "no profile" in capsys.readouterr().err


def test_the_tracker_takes_an_enrolled_profile_by_id(photos, tmp_path, capsys):
    from body.keypoint_file import load_keypoints

    store, clip = tmp_path / "store", tmp_path / "clip"
    assert enroll_main(["--photos", str(photos), "--height", "1.79", "--store", str(store), "--iterations", "20"]) == 0
    profile_id = capsys.readouterr().out.split()[0]
    assert rewind_main(["synth", "clip", "--out", str(clip), "--seconds", "1", "--identity-seed", str(IDENTITY),
                        "--no-render"]) == 0
    tracked = {}
    for prior in ("exemplar", "none"):
        out = tmp_path / f"{prior}.json"
        assert rewind_main(["track", str(clip), "--out", str(out), "--profile-id", profile_id, "--store", str(store),
                            "--prior", prior]) == 0
        tracked[prior] = load_keypoints(out).keypoints
    assert np.isfinite(tracked["exemplar"]).all() and np.abs(tracked["exemplar"] - tracked["none"]).max() > 1e-4
    assert rewind_main(["track", str(clip), "--out", str(tmp_path / "x.json"), "--profile-id", "nobody",
                        "--store", str(store)]) == 2
    assert "not a profile id" in capsys.readouterr().err


@pytest.mark.parametrize("problem, message", [
    ("text only", "no photos found"),
    ("corrupt", "9 usable photos of 10, at least 10 needed; photo-00.jpg: not a readable image"),
    ("no keypoints", "9 usable photos of 10, at least 10 needed; photo-00.jpg: no keypoints"),
])
def test_bad_photo_folders_are_refused_and_nothing_is_stored(photos, tmp_path, capsys, problem, message):
    import shutil

    folder = tmp_path / "in"
    if problem == "text only":
        folder.mkdir()
        (folder / "notes.txt").write_text("not a photo")
    else:
        shutil.copytree(photos, folder)
        if problem == "corrupt":
            (folder / "photo-00.jpg").write_bytes(b"\xff\xd8\xff garbage")
        else:
            (folder / "photo-00.keypoints.json").unlink()
    store = tmp_path / "store"
    argv = ["--photos", str(folder), "--height", "1.7", "--store", str(store), "--keypoints", "sidecars"]
    assert enroll_main(argv + ["--min-photos", "10"]) == 2  # a bad photo is skipped: refused only below the minimum
    assert message in capsys.readouterr().err
    assert not store.exists() or not any(store.iterdir())
