"""Motion folders of a benchmark config: BVH and ASF/AMC files with their labels."""

import json

import pytest
from bvh_fixtures import amc_text, asf_text, cmu_bvh_text, cmu_walk

from synth.dataset import BenchmarkConfig, SplitConfig
from synth.mocap import MotionFileError
from synth.motion_library import MotionFolder, motion_files

NAMES = r"take-(?P<content>[a-z]+)_(?P<style>[a-z]+)_\d+"


@pytest.fixture
def folder(tmp_path):
    walk = cmu_walk(8, 120.0)
    (tmp_path / "take-walk_proud_001.bvh").write_text(cmu_bvh_text("original", walk, 120.0))
    (tmp_path / "take-run_tired_002.bvh").write_text(cmu_bvh_text("motionbuilder", walk, 120.0))
    (tmp_path / "11.asf").write_text(asf_text())
    (tmp_path / "11_01.amc").write_text(amc_text(walk))
    (tmp_path / "notes.txt").write_text("not a motion")
    return tmp_path


def test_a_folder_lists_bvh_and_amc_files_with_the_skeleton_of_each(folder):
    files = motion_files(MotionFolder(str(folder)), folder)
    assert [f.path.name for f in files] == ["11_01.amc", "take-run_tired_002.bvh", "take-walk_proud_001.bvh"]
    assert files[0].asf == folder / "11.asf" and files[1].asf is None


def test_labels_come_from_the_file_name(folder):
    files = motion_files(MotionFolder(str(folder), labels=NAMES), folder)
    assert [(f.style, f.content) for f in files] == [("", ""), ("tired", "run"), ("proud", "walk")]


def test_labels_come_from_a_json_beside_each_file(folder):
    (folder / "take-run_tired_002.json").write_text(json.dumps({"content": 4, "style": 2}))
    files = {f.path.name: f for f in motion_files(MotionFolder(str(folder), labels="json"), folder)}
    assert (files["take-run_tired_002.bvh"].style, files["take-run_tired_002.bvh"].content) == ("2", "4")
    assert files["take-walk_proud_001.bvh"].style == ""  # no JSON beside it


def test_an_amc_without_any_skeleton_is_an_error_naming_it(folder):
    (folder / "11.asf").unlink()
    with pytest.raises(MotionFileError, match=r"11_01\.amc: no skeleton"):
        motion_files(MotionFolder(str(folder)), folder)


def test_a_missing_folder_has_no_files(tmp_path):
    assert motion_files(MotionFolder("mocap/absent"), tmp_path) == []


def test_a_config_takes_several_motion_folders_and_round_trips():
    config = BenchmarkConfig.from_dict({
        "name": "two-folders",
        "splits": {"train": {"identities": 2, "first_identity_seed": 0, "clips_per_identity": 1, "clip_frames": 30}},
        "motion_dirs": [{"path": "mocap/bandai_namco_1", "labels": NAMES}, "mocap/cmu_asf_amc"],
    })
    assert config.motion_dirs == (MotionFolder("mocap/bandai_namco_1", NAMES), MotionFolder("mocap/cmu_asf_amc"))
    assert BenchmarkConfig.from_dict(config.to_dict()) == config


def test_an_unknown_clip_source_is_refused():
    with pytest.raises(ValueError, match="unknown clip source.*bvh"):
        SplitConfig(identities=1, first_identity_seed=0, clips_per_identity=1, clip_frames=30, sources=("bvh",))


def test_motion_shares_are_stable_and_near_their_fractions(tmp_path):
    from synth.motion_library import MotionFile, share_of

    files = [MotionFile(tmp_path / f"take_{k:04d}.bvh", None, "", "") for k in range(2000)]
    shares = {"train": 0.8, "test": 0.2}
    assigned = [share_of(f, shares) for f in files]
    assert 0.75 < assigned.count("train") / len(files) < 0.85
    assert [share_of(f, shares) for f in files[::-1]][::-1] == assigned  # by name, not by order


def test_a_split_drawing_from_an_undefined_share_is_refused():
    with pytest.raises(ValueError, match="draw from motion share.*novel"):
        BenchmarkConfig(name="x", splits={"test": SplitConfig(1, 0, 1, 30, motion_share="novel")},
                        motion_shares={"train": 0.9, "test": 0.1})


@pytest.mark.slow
def test_splits_on_separate_shares_never_perform_the_same_motion_file(tmp_path, anny_body):
    import json

    from synth.dataset import build_dataset

    motions = tmp_path / "motions"
    motions.mkdir()
    for k in range(8):
        (motions / f"take_{k}.bvh").write_text(cmu_bvh_text("original", cmu_walk(240, 120.0), 120.0))
    split = dict(first_identity_seed=0, clips_per_identity=3, clip_frames=30, sources=("mocap",))
    config = BenchmarkConfig(
        name="shares", mocap_fraction=1.0, motion_dirs=(MotionFolder(str(motions)),),
        motion_shares={"train": 0.5, "test": 0.5},
        splits={"train": SplitConfig(identities=2, motion_share="train", **split),
                "test": SplitConfig(identities=1, motion_share="test", **{**split, "first_identity_seed": 50})},
    )
    out = build_dataset(tmp_path / "ds", config, progress=False)
    summary = json.loads((out / "dataset.json").read_text())["splits"]
    assert summary["train"]["mocap_share"] == 1.0 and summary["test"]["mocap_share"] == 1.0
    assert summary["test"]["shares_motion_file_with_train"] == 0.0
