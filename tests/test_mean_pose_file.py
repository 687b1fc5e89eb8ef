"""The mean-pose baseline's file: what is written is read back, and a wrong file says why."""

import json

import numpy as np
import pytest

from tracker.mean_pose_file import load_mean_pose, save_mean_pose


def _pose():
    return np.random.default_rng(0).normal(size=(56, 3))


def test_a_mean_pose_and_its_provenance_round_trip(tmp_path):
    path = tmp_path / "mean-pose.json"
    save_mean_pose(path, _pose(), command="rewind mean-pose", code_version="abc")
    assert np.allclose(load_mean_pose(path), _pose(), atol=1e-6)
    payload = json.loads(path.read_text())
    assert payload["command"] == "rewind mean-pose" and payload["frame"] == "device-local"
    assert not list(tmp_path.glob("*.tmp"))


def test_a_pose_of_the_wrong_shape_is_not_written(tmp_path):
    with pytest.raises(ValueError, match=r"\(56, 3\) finite metres, got \(16, 3\)"):
        save_mean_pose(tmp_path / "mean-pose.json", np.zeros((16, 3)))
    assert not (tmp_path / "mean-pose.json").exists()


@pytest.mark.parametrize("edit, message", [
    (lambda p: p.update(format="rewind.checkpoint/1"), "not a mean-pose file"),
    (lambda p: p["keypoint_names"].reverse(), "its keypoints are not the toolkit's 56"),
    (lambda p: p.update(keypoints=p["keypoints"][:10]), "expected 56 finite"),
    (lambda p: p["keypoints"][3].__setitem__(0, "x"), "expected 56 [x, y, z]"),
])
def test_a_damaged_file_is_refused_with_what_is_wrong(tmp_path, edit, message):
    path = tmp_path / "mean-pose.json"
    save_mean_pose(path, _pose())
    payload = json.loads(path.read_text())
    edit(payload)
    path.write_text(json.dumps(payload))
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("(", r"\(")):
        load_mean_pose(path)
