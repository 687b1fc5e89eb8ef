"""Real styled motion at scale: chained captures, one real style per identity, a novel-motion
share, and exemplars from clips of the identity that are never tracked."""

import json

import numpy as np
import pytest
from bvh_fixtures import cmu_bvh_text, cmu_walk

from synth.dataset import NOVEL, BenchmarkConfig, ClipMaker, ExemplarPool, SplitConfig, WindowDataset
from synth.motion import Motion
from synth.motion_library import MotionFolder
from synth.performance import BLEND_FRAMES, chain, heading, turned
from synth.skeleton_geometry import axis_rotations

NAMES = r"take-(?P<content>[a-z]+)_(?P<style>[a-z]+)_\d+"


def _still(frames: int, yaw: float, xy: tuple[float, float], joints: int = 3) -> Motion:
    rotations = np.tile(np.eye(3), (frames, joints, 1, 1))
    rotations[:, 0] = axis_rotations(2, np.full(frames, yaw))
    translation = np.zeros((frames, 3))
    translation[:, :2] = xy
    return Motion(rotations, translation)


def test_a_chained_clip_starts_where_and_facing_the_way_the_last_one_stopped():
    a = _still(30, 0.4, (1.0, 2.0))
    b = _still(30, -1.0, (-5.0, 3.0))
    joined = chain([a, b])
    assert len(joined) == 60 - BLEND_FRAMES
    assert heading(joined, len(joined) - 1) == pytest.approx(0.4)
    assert np.allclose(joined.translation[:, :2], [1.0, 2.0])  # no jump anywhere


def test_turning_a_motion_turns_its_heading_and_its_path():
    walk = _still(5, 0.0, (0.0, 0.0))
    walk = Motion(walk.rotations, np.stack([np.zeros(5), -np.arange(5.0), np.zeros(5)], axis=1))
    turned_walk = turned(walk, np.pi / 2, np.array([1.0, 0.0]))
    assert heading(turned_walk, 0) == pytest.approx(np.pi / 2)
    assert np.allclose(turned_walk.translation[-1], [1.0 + 4.0, 0.0, 0.0])  # walking on along its new heading


def test_clips_too_short_to_crossfade_are_refused():
    with pytest.raises(ValueError, match="at least 20 frames"):
        chain([_still(30, 0, (0, 0)), _still(12, 0, (0, 0))])


@pytest.fixture
def styled_takes(tmp_path):
    folder = tmp_path / "takes"
    folder.mkdir()
    for k, (content, style) in enumerate([("walk", "proud"), ("run", "proud"), ("walk", "tired"),
                                          ("run", "tired"), ("kick", "proud"), ("walk", "giant")]):
        # 40 frames at 30 fps: shorter than every clip below, so clips are chains
        (folder / f"take-{content}_{style}_{k:03d}.bvh").write_text(cmu_bvh_text("original", cmu_walk(160, 120.0), 120.0))
    return folder


def _config(folder, **splits) -> BenchmarkConfig:
    return BenchmarkConfig(name="styled", mocap_fraction=1.0, motion_dirs=(MotionFolder(str(folder), NAMES),),
                           motion_shares={"train": 1.0}, novel_styles=("giant",), novel_contents=("kick",),
                           identity_styles=True, exemplar_clips=1, splits=splits)


def test_novel_styles_and_contents_form_their_own_share_and_no_other(styled_takes):
    from dataclasses import replace

    config = replace(_config(styled_takes, train=SplitConfig(1, 0, 1, 30, motion_share="train")), identity_styles=False)
    maker = ClipMaker(config)
    novel = {f.path.name for f in maker.files(0, NOVEL)}
    assert novel == {"take-kick_proud_004.bvh", "take-walk_giant_005.bvh"}
    assert not novel & {f.path.name for f in maker.files(0, "train")}


def test_each_identity_performs_the_files_of_one_style_label(styled_takes):
    maker = ClipMaker(_config(styled_takes, train=SplitConfig(1, 0, 1, 30, motion_share="train")))
    styles = {seed: {f.style for f in maker.files(seed, "train")} for seed in range(12)}
    assert all(len(s) == 1 for s in styles.values())
    assert {next(iter(s)) for s in styles.values()} == {"proud", "tired"}  # both labels drawn over identities


@pytest.mark.slow
def test_short_captures_are_chained_never_replaced_by_procedural_motion(styled_takes, tmp_path):
    from synth.dataset import build_dataset

    config = _config(styled_takes, train=SplitConfig(2, 0, 2, 90, motion_share="train"),
                     test_novel=SplitConfig(1, 50, 1, 90, motion_share=NOVEL))
    out = build_dataset(tmp_path / "ds", config, progress=False)
    sources = np.load(out / "train" / "shard-00000" / "source.npy")
    assert all(s.count("|") >= 2 for s in sources)  # 90 frames need at least three 40-frame takes
    summary = json.loads((out / "dataset.json").read_text())["splits"]
    assert summary["train"]["procedural_share"] == 0.0
    assert summary["test_novel"]["shares_motion_file_with_train"] == 0.0


@pytest.mark.slow
def test_exemplars_come_from_reserved_clips_fixed_per_clip_and_drawn_anew_for_training(styled_takes, tmp_path):
    from body.identity import canonicalize
    from synth.dataset import build_dataset

    config = _config(styled_takes, train=SplitConfig(2, 0, 2, 60, motion_share="train"))
    out = build_dataset(tmp_path / "ds", config, progress=False)
    pool = np.load(out / "train" / ExemplarPool.FILE)
    assert pool.shape == (2, 128 // 4, 56, 3)
    tracked = canonicalize(np.load(out / "train" / "shard-00000" / "keypoints.npy").reshape(-1, 56, 3))
    gaps = np.abs(pool.reshape(-1, 1, 56 * 3) - tracked.reshape(1, -1, 56 * 3)).max(axis=-1)
    assert gaps.min() > 1e-4  # no pool pose is a tracked pose
    fixed = WindowDataset(out, "train", 30)
    assert np.array_equal(fixed[0]["exemplars"], fixed[0]["exemplars"])
    drawn = WindowDataset(out, "train", 30, resample_exemplars=True, seed=0)
    assert not np.array_equal(drawn[0]["exemplars"], drawn[0]["exemplars"])
    assert drawn[0]["exemplars"].shape == (10, 56, 3)
    # what a photo of a pool pose shows is that pose
    from synth.grounding import pose_sequence

    maker = ClipMaker(config)
    rows = ExemplarPool.load(out / "train", [0, 1]).clip_indices(1, 0)
    shown = pose_sequence(maker.body, maker.identity(1).shape_tensor(), maker.pool_poses(1, config.splits["train"], rows))
    assert np.allclose(canonicalize(shown), pool[1, rows], atol=1e-4)


def test_a_clip_is_tracked_with_its_enrolled_exemplars_when_asked(tmp_path):
    from body.identity import IdentityPrior, canonicalize
    from tracker.evaluation import clip_prior, tracked_clip_exemplars

    poses = canonicalize(np.random.default_rng(0).normal(scale=0.3, size=(1, 40, 56, 3)))
    prior = IdentityPrior(1.7, "anny", tuple("abcdef"), (0.5,) * 6, np.full(52, 0.1), poses[0, :10])
    pool = ExemplarPool(poses.astype(np.float32), [7])
    enrolled = tmp_path / "enrolled"
    enrolled.mkdir()
    np.save(enrolled / "7-3.npy", poses[0, 20:29].astype(np.float32))
    assert np.allclose(clip_prior(prior, pool, 7, 3).exemplars, pool.for_clip(7, 3))
    assert clip_prior(prior, pool, 7, 3, enrolled=enrolled).exemplars.shape == (9, 56, 3)
    tracked = clip_prior(prior, pool, 7, 3, tracked=poses[0]).exemplars
    assert np.allclose(tracked, tracked_clip_exemplars(poses[0])) and not np.allclose(tracked, pool.for_clip(7, 3))
    with pytest.raises(FileNotFoundError, match="benchmarks.enrolled_exemplars"):
        clip_prior(prior, pool, 7, 4, enrolled=enrolled)


def test_the_tracked_clip_reference_takes_canonical_poses_spread_over_the_clip():
    from body.identity import canonicalize
    from tracker.evaluation import tracked_clip_exemplars

    world = np.random.default_rng(1).normal(scale=0.3, size=(50, 56, 3)) + np.array([2.0, -1.0, 0.9])
    poses = tracked_clip_exemplars(world, count=5)
    assert poses.shape == (5, 56, 3)
    assert np.allclose(poses[0], canonicalize(world[0])) and np.allclose(poses[-1], canonicalize(world[-1]))
    assert np.allclose(poses[2], canonicalize(world[24])) or np.allclose(poses[2], canonicalize(world[25]))


def test_a_clips_fixed_exemplars_spread_over_the_pool():
    pool = ExemplarPool(np.zeros((1, 96, 56, 3), dtype=np.float32), [5])
    rows = pool.clip_indices(5, 0)
    assert np.array_equal(rows, pool.clip_indices(5, 0)) and not np.array_equal(rows, pool.clip_indices(5, 1))
    assert (np.diff(rows) > 0).all() and rows[0] < 10 and rows[-1] >= 86  # one in each tenth
