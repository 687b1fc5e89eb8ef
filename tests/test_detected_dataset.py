"""A benchmark split copied with the image front-end's detections (`rewind vision detect-split`)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from synth.dataset import FIELDS, WindowDataset
from tracker.detected_dataset import build_detected_split

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]
EGO = REPO / "vision" / "checkpoints" / "ego.pt"


@pytest.fixture(scope="module")
def source(tiny_benchmark, tmp_path_factory):
    """A copy of the shared tiny benchmark: the tests of other modules add files to theirs."""
    copy = tmp_path_factory.mktemp("source") / "tiny"
    shutil.copytree(tiny_benchmark, copy)
    return copy


@pytest.fixture(scope="module")
def detected(source, tmp_path_factory):
    out = tmp_path_factory.mktemp("detected") / "copy"
    summary = build_detected_split(source, out, "train", EGO, every=2, progress=False)
    return out, summary


def _stacked(root: Path, key: str) -> np.ndarray:
    return np.concatenate([np.load(s / f"{key}.npy") for s in sorted((root / "train").glob("shard-*"))])


def test_every_nth_clip_is_kept_with_its_stored_fields(source, detected):
    out, summary = detected
    assert summary["clips"] == 2 and summary["detections"]["every"] == 2
    for key in FIELDS:
        if key != "detections":
            np.testing.assert_array_equal(_stacked(out, key), _stacked(source, key)[[0, 2]])


def test_the_detections_are_the_networks_not_the_simulated_ones(source, detected):
    out, _ = detected
    found, simulated = _stacked(out, "detections"), _stacked(source, "detections")[[0, 2]]
    assert found.shape == simulated.shape and found.dtype == np.float32
    assert not np.allclose(found, simulated)
    hits = found[..., 2] > 0
    assert hits.mean() > 0.2  # it finds keypoints, at pixels inside the image
    assert (found[..., :2][hits] >= -1).all() and (found[..., :2][hits] <= 256).all()
    assert (found[~hits] == 0).all()  # a miss is [0, 0, 0], as the simulated detector writes it


def test_the_copy_trains_as_a_dataset_and_records_the_network(detected):
    out, _ = detected
    windows = WindowDataset(out, "train", window=16)
    assert len(windows) == 2 and windows[0]["exemplars"].shape == (10, 56, 3)
    record = json.loads((out / "dataset.json").read_text())["splits"]["train"]["detections"]
    assert record["front_end"] == str(EGO) and len(record["front_end_digest"]) == 12


def test_a_rerun_keeps_the_finished_shards(source, detected):
    out, _ = detected
    shards = sorted((out / "train").glob("shard-*"))
    stamps = [(s / "detections.npy").stat().st_mtime_ns for s in shards]
    build_detected_split(source, out, "train", EGO, every=2, progress=False)
    assert [(s / "detections.npy").stat().st_mtime_ns for s in shards] == stamps


def test_worker_processes_write_what_one_process_writes(source, detected, tmp_path):
    out, _ = detected
    build_detected_split(source, tmp_path / "parallel", "train", EGO, every=2, workers=2, progress=False)
    for key in FIELDS:
        if key != "detections":
            np.testing.assert_array_equal(_stacked(tmp_path / "parallel", key), _stacked(out, key))
    # to well within a pixel: the workers run the network on one thread each, and a sum over
    # other threads rounds otherwise (up to 0.2 px after the sub-pixel refinement)
    np.testing.assert_allclose(_stacked(tmp_path / "parallel", "detections"), _stacked(out, "detections"), atol=0.5)


def test_shards_keeps_the_split_to_its_first_shards(source, detected, tmp_path):
    out, _ = detected
    summary = build_detected_split(source, tmp_path / "first", "train", EGO, every=2, progress=False, shards=1)
    assert summary["clips"] == 1 and summary["shards"] == 1 and summary["detections"]["shards"] == 1
    assert [s.name for s in (tmp_path / "first" / "train").glob("shard-*")] == ["shard-00000"]
    np.testing.assert_array_equal(_stacked(tmp_path / "first", "clip_seed"), _stacked(out, "clip_seed")[:1])


def test_the_copy_may_not_overwrite_its_source(source):
    with pytest.raises(ValueError, match="must not overwrite"):
        build_detected_split(source, source, "train", EGO)


def test_the_cli_names_a_split_the_dataset_lacks(source, tmp_path):
    result = subprocess.run([sys.executable, "-m", "cli.main", "vision", "detect-split", "--model", str(EGO),
                             "--data", str(source), "--split", "test", "--out", str(tmp_path / "x")],
                            capture_output=True, text=True, cwd=REPO)
    assert result.returncode != 0 and "has no split 'test'" in result.stderr
    assert "Traceback" not in result.stderr
