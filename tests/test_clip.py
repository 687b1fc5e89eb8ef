"""The clip format and `rewind synth clip`."""

import json
import shutil

import numpy as np
import pytest

from cli.main import main as rewind_main
from synth.clip import ClipError, load_clip

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def clip_dir(anny_body, tmp_path_factory):
    out = tmp_path_factory.mktemp("clips") / "a"
    assert rewind_main(["synth", "clip", "--out", str(out), "--seconds", "2", "--identity-seed", "5", "--no-render"]) == 0
    return out


def test_a_clip_loads_with_matching_poses_keypoints_and_ground_truth(clip_dir):
    clip = load_clip(clip_dir)
    assert len(clip) == 60 and clip.fps == 30.0
    assert clip.camera_poses.shape == (60, 2, 4, 4) and clip.keypoints2d.shape == (60, 2, 56, 3)
    assert clip.gt.identity is not None and clip.gt.identity.num_exemplars == 10
    assert clip.rig.baseline == pytest.approx(0.11)


def test_clips_are_bit_for_bit_reproducible_from_their_seeds(clip_dir, tmp_path):
    again = tmp_path / "again"
    assert rewind_main(["synth", "clip", "--out", str(again), "--seconds", "2", "--identity-seed", "5", "--no-render"]) == 0
    for name in ("rig.json", "poses.json", "keypoints2d.json", "gt.json"):
        assert (again / name).read_bytes() == (clip_dir / name).read_bytes(), name


def test_another_identity_seed_gives_another_person(clip_dir, tmp_path):
    other = tmp_path / "other"
    assert rewind_main(["synth", "clip", "--out", str(other), "--seconds", "2", "--identity-seed", "6", "--no-render"]) == 0
    assert load_clip(other).gt.identity.height_m != load_clip(clip_dir).gt.identity.height_m


def _break(clip_dir, tmp_path, name, edit):
    broken = tmp_path / "broken"
    shutil.copytree(clip_dir, broken)
    data = json.loads((broken / name).read_text())
    edit(data)
    (broken / name).write_text(json.dumps(data))
    return broken


@pytest.mark.parametrize(
    "name, edit, message",
    [
        ("poses.json", lambda d: d["frames"][3].pop("T_world_left"), r"poses.json: frames\[3\].T_world_left: expected a finite 4x4"),
        ("poses.json", lambda d: d["frames"][2].__setitem__("timestamp", 0.0), r"poses.json: frames\[2\].timestamp: timestamps must increase"),
        ("poses.json", lambda d: d.update(fps=-1), "poses.json: fps: expected a positive number"),
        ("keypoints2d.json", lambda d: d["frames"].pop(), "keypoints2d.json: frames: expected 60 x 2 x 56 x 3"),
        ("keypoints2d.json", lambda d: d.update(views=["right", "left"]), "keypoints2d.json: views"),
        ("rig.json", lambda d: d["left"].update(model="fish"), "rig.json: .*left.model"),
        ("gt.json", lambda d: (d["keypoints"].pop(), d["timestamps"].pop()), "gt.json: keypoints: 59 frames, but poses.json has 60"),
    ],
)
def test_a_malformed_clip_is_rejected_naming_file_and_field(clip_dir, tmp_path, name, edit, message):
    with pytest.raises(ClipError, match=message):
        load_clip(_break(clip_dir, tmp_path, name, edit))


def test_a_clip_without_images_or_keypoints_is_rejected(clip_dir, tmp_path):
    broken = tmp_path / "bare"
    shutil.copytree(clip_dir, broken)
    (broken / "keypoints2d.json").unlink()
    with pytest.raises(ClipError, match="no images .* and no keypoints2d.json"):
        load_clip(broken)
