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
