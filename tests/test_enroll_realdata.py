"""Enrolment on the real COCO photos of the shared data, with sidecars made from their
COCO-WholeBody annotations (skips when the data is absent)."""

import json
import shutil

import pytest

from cli.enroll_cmd import main as enroll_main
from tests.conftest import shared_data_dir

COCO = shared_data_dir() / "photos" / "coco"
pytestmark = [pytest.mark.slow, pytest.mark.realdata,
              pytest.mark.skipif(not (COCO / "test_coco_wholebody.json").is_file(), reason="no ../shared/data/photos/coco")]


def coco_sidecars(out):
    """The photos with one NAME.keypoints.json each: every annotated person of the photo
    (enrolment takes the largest)."""
    data = json.loads((COCO / "test_coco_wholebody.json").read_text())
    out.mkdir()
    for image in data["images"]:
        people = [a for a in data["annotations"] if a["image_id"] == image["id"] and a["num_keypoints"] > 0]
        shutil.copy(COCO / image["file_name"], out / image["file_name"])
        (out / image["file_name"]).with_suffix(".keypoints.json").write_text(json.dumps({"people": people}))
    return out


def test_real_photos_enrol_from_coco_wholebody_sidecars(tmp_path, capsys):
    photos = coco_sidecars(tmp_path / "coco")
    report = tmp_path / "report.png"
    argv = ["--photos", str(photos), "--height", "1.70", "--store", str(tmp_path / "store"), "--iterations", "300",
            "--report", str(report), "--json"]
    assert enroll_main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["photos_used"] == 4 and out["num_exemplars"] == 4 and out["warnings"]
    assert out["focal_length_from"] == ["default"] and out["mean_residual_px"] < 25.0
    assert report.stat().st_size > 10_000
