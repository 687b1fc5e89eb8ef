"""The synthetic benchmark on disk and its torch datasets."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from synth.dataset import BenchmarkConfig, OnTheFlyWindows, SplitConfig, WindowDataset, build_dataset

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def config():
    return BenchmarkConfig(
        name="tiny",
        splits={
            "train": SplitConfig(identities=2, first_identity_seed=0, clips_per_identity=2, clip_frames=40),
            "test": SplitConfig(identities=1, first_identity_seed=900, clips_per_identity=1, clip_frames=196),
        },
        mocap_fraction=0.0,
        shard_clips=3,
    )


@pytest.fixture(scope="module")
def dataset(anny_body, config, tmp_path_factory):
    return build_dataset(tmp_path_factory.mktemp("ds") / "tiny", config, progress=False)


def test_splits_are_sharded_by_identity(dataset):
    train = np.concatenate([np.load(s / "identity_seed.npy") for s in sorted((dataset / "train").glob("shard-*"))])
    test = np.load(dataset / "test" / "shard-00000" / "identity_seed.npy")
    assert sorted(set(train)) == [0, 1] and list(test) == [900]
    assert len(list((dataset / "train").glob("shard-*"))) == 2  # 4 clips, 3 per shard


def test_windows_carry_observations_ground_truth_and_priors(dataset):
    windows = WindowDataset(dataset, "train", window=20)
    assert len(windows) == 8
    item = windows[5]
    assert item["keypoints"].shape == (20, 56, 3) and item["detections"].shape == (20, 2, 56, 3)
    assert item["camera_poses"].shape == (20, 2, 4, 4) and item["exemplars"].shape == (10, 56, 3)
    assert item["bone_lengths"].shape == (52,) and 1.4 < float(item["height"]) < 2.1
    batch = next(iter(torch.utils.data.DataLoader(windows, batch_size=4)))
    assert batch["keypoints"].shape == (4, 20, 56, 3)


def test_an_interrupted_build_resumes_to_the_same_data(dataset, config, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(dataset, copy)
    shutil.rmtree(copy / "train" / "shard-00001")
    (copy / "train" / "shard-00001.partial").mkdir()  # what a killed build leaves
    build_dataset(copy, config, ["train"], progress=False)
    for name in ("keypoints.npy", "detections.npy"):
        assert (copy / "train/shard-00001" / name).read_bytes() == (dataset / "train/shard-00001" / name).read_bytes()


def test_on_the_fly_windows_match_the_on_disk_items_and_repeat(config):
    windows = OnTheFlyWindows([0, 1], window=30, length=4, config=config)
    a, b = windows[2], windows[2]
    assert a["keypoints"].shape == (30, 56, 3) and a["exemplars"].shape == (10, 56, 3)
    assert torch.equal(a["detections"], b["detections"])


def test_the_committed_benchmark_definition_loads_with_196_frame_test_sequences():
    config = BenchmarkConfig.load(REPO / "benchmarks/configs/synthetic.yaml")
    assert config.splits["test"].clip_frames % 196 == 0 and config.splits["test_long"].clip_frames == 10 * 196
    seeds = [set(config.splits[s].identity_seeds()) for s in ("train", "val", "test")]
    assert not (seeds[0] & seeds[1]) and not (seeds[0] & seeds[2]) and not (seeds[1] & seeds[2])
