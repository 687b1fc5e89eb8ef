"""Shared fixtures. The Anny model is built once per test session (about a minute on a
machine without its cache, under ANNY_CACHE_DIR or ~/.cache/rewind/anny)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from body import skeleton

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """`REWIND_DATA`, else the `shared/data` folder beside the checkout."""
    return Path(os.environ.get("REWIND_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def anny_body():
    from body.models.anny_model import AnnyBody

    return AnnyBody()


@pytest.fixture
def skeleton_sequence():
    """(T=12, 56, 3) a random but finite keypoint sequence, feet above the floor."""
    rng = np.random.default_rng(0)
    kp = rng.normal(scale=0.3, size=(12, skeleton.NUM_KEYPOINTS, 3))
    kp[..., 2] = np.abs(kp[..., 2]) + 0.2
    return kp


@pytest.fixture(scope="session")
def keypoint_clip(anny_body, tmp_path_factory):
    """`rewind synth clip` of identity 100001: 1 s, keypoint level (no images)."""
    from cli.main import main as rewind_main

    folder = tmp_path_factory.mktemp("clip") / "clip"
    argv = ["synth", "clip", "--out", str(folder), "--seconds", "1", "--identity-seed", "100001", "--no-render"]
    assert rewind_main(argv) == 0
    return folder


@pytest.fixture(scope="session")
def enrolment_photos(anny_body, tmp_path_factory):
    """`rewind synth photos` of identity 100001: 10 photos with their true 2D keypoints
    plus 3 px noise and depth (under a random scale and shift) as sidecars, and gt.json."""
    from cli.main import main as rewind_main

    folder = tmp_path_factory.mktemp("photos") / "me"
    argv = ["synth", "photos", "--out", str(folder), "--identity-seed", "100001", "--sidecars", "--noise-px", "3"]
    assert rewind_main(argv) == 0
    return folder


@pytest.fixture(scope="session")
def tiny_benchmark(anny_body, tmp_path_factory):
    """A benchmark of one identity: 3 training clips of 24 frames, 2 clips per shard."""
    from synth.dataset import BenchmarkConfig, SplitConfig, build_dataset

    config = BenchmarkConfig(
        name="tiny",
        splits={"train": SplitConfig(identities=1, first_identity_seed=0, clips_per_identity=3, clip_frames=24)},
        mocap_fraction=0.0, shard_clips=2,
    )
    return build_dataset(tmp_path_factory.mktemp("benchmark") / "tiny", config, progress=False)
