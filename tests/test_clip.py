"""The clip format and `rewind synth clip`."""

import json
import shutil

import pytest

from cli.main import main as rewind_main
from body.clip import ClipError, load_clip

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


def test_a_rendered_clip_decodes_to_one_stereo_pair_per_pose(anny_body, tmp_path):
    out = tmp_path / "rendered"
    assert rewind_main(["synth", "clip", "--out", str(out), "--seconds", "0.5", "--identity-seed", "2"]) == 0
    clip = load_clip(out)
    frames = {view: list(clip.frames(view)) for view in ("left", "right")}
    assert len(frames["left"]) == len(frames["right"]) == len(clip) == 15
    image = frames["left"][7]
    assert image.shape == (256, 256, 3)
    assert (image[0, 0] < 10).all() and image[128].std() > 5, "black outside the image circle, a scene inside"


def test_a_bvh_clip_is_retargeted_onto_the_identity(anny_body, tmp_path):
    from bvh_fixtures import humanoid, write_bvh
    from test_joint_map import SCHEMES

    bvh = write_bvh(tmp_path / "pose.bvh", humanoid(SCHEMES["mixamo"], scale=100.0), n_frames=30)
    out = tmp_path / "bvh_clip"
    assert rewind_main(["synth", "clip", "--out", str(out), "--bvh", str(bvh), "--seconds", "1", "--no-render"]) == 0
    assert len(load_clip(out)) == 30


def test_an_unmappable_bvh_is_a_clear_error(anny_body, tmp_path, capsys):
    from bvh_fixtures import humanoid, write_bvh

    names = {"hips": "Pelvis_jnt", "spine": "Torso_jnt", "head": "Skull_jnt", "neck": "Neck_jnt"}
    bvh = write_bvh(tmp_path / "odd.bvh", humanoid(names, scale=100.0), n_frames=5)
    assert rewind_main(["synth", "clip", "--out", str(tmp_path / "x"), "--bvh", str(bvh), "--no-render"]) == 2
    err = capsys.readouterr().err
    assert "left_thigh" in err and "--mapping" in err
    assert not (tmp_path / "x").exists(), "nothing written"


@pytest.mark.realdata
def test_a_clip_can_use_a_real_fisheye_calibration(anny_body, tmp_path):
    from conftest import shared_data_dir

    calibration = shared_data_dir() / "cameras/egowholemocap/fisheye.calibration.json"
    if not calibration.is_file():
        pytest.skip(f"real calibration absent: {calibration}")
    out = tmp_path / "real_rig"
    assert rewind_main(["synth", "clip", "--out", str(out), "--seconds", "0.5", "--rig", str(calibration), "--no-render"]) == 0
    clip = load_clip(out)
    assert clip.rig.left.width == 1280 and clip.rig.baseline == pytest.approx(0.11)
    seen = clip.keypoints2d[..., 2] > 0
    assert seen.mean() > 0.3 and (clip.keypoints2d[..., 0][seen] < 1280).all()
