"""The 2D-to-3D lifter: its normalisation, its training target and a short training run."""

import numpy as np
import pytest
import roma
import torch

from body import skeleton
from body.geometry import procrustes_align
from enroll.lifter import BODY, Lifter, LifterConfig, lift, normalise, to_camera
from enroll.lifter_train import LEGS, UPPER, _turned, augment, observe, random_views, target, train


def _poses(n: int, seed: int = 0, augmented: bool = True) -> torch.Tensor:
    """(n, 16, 3) world poses: a standing stick figure (Z up, facing -Y, left at +X),
    augmented at random as for training."""
    names = {"head": (0, 0, 1.65), "neck": (0, 0, 1.45), "shoulder": (0.18, 0, 1.42), "elbow": (0.2, 0, 1.15),
             "wrist": (0.22, 0, 0.9), "hip": (0.1, 0, 0.95), "knee": (0.11, 0, 0.52), "ankle": (0.12, 0, 0.1),
             "toe": (0.12, -0.15, 0.03)}
    rest = torch.zeros(len(BODY), 3)
    for name, k in skeleton.INDEX.items():
        if k < len(BODY):
            x, y, z = names[name.split("_", 1)[-1]]
            rest[k] = torch.tensor([-x if name.startswith("right") else x, y, z])
    rest = rest.expand(n, -1, -1)
    return augment(rest, torch.Generator().manual_seed(seed)) if augmented else rest


def test_normalised_inputs_do_not_depend_on_where_the_camera_points():
    camera = random_views(_poses(1), torch.Generator().manual_seed(1))
    turned = camera @ roma.rotvec_to_rotmat(torch.tensor([0.1, -0.25, 0.05])).T  # the camera turned in place
    present = torch.ones(1, len(BODY), dtype=torch.bool)
    a, _, _ = normalise(camera[..., :2] / camera[..., 2:], present)
    b, _, _ = normalise(turned[..., :2] / turned[..., 2:], present)
    # the same up to a turn about the virtual camera's axis (and the perspective of the
    # 2D centre, which is not quite the centre's ray)
    assert torch.allclose(torch.cdist(a, a), torch.cdist(b, b), atol=2e-3)
    assert not torch.allclose(camera[..., :2] / camera[..., 2:], turned[..., :2] / turned[..., 2:], atol=1e-2)


def test_the_training_target_is_the_true_shape_in_the_photo_camera():
    camera = random_views(_poses(4), torch.Generator().manual_seed(2))
    present = torch.ones(4, len(BODY), dtype=torch.bool)
    _, rotation, spread = normalise(camera[..., :2] / camera[..., 2:], present)
    back = to_camera(target(camera, rotation, spread), rotation, spread)
    assert (procrustes_align(back, camera) - camera).norm(dim=-1).max() < 1e-4
    # with the scale fixed, only the size (NOMINAL_SPREAD_M) may differ: no rotation or mirror
    centred = camera - camera.mean(1, keepdim=True)
    s = (back * centred).sum((1, 2)) / back.square().sum((1, 2))
    assert (s[:, None, None] * back - centred).norm(dim=-1).max() < 1e-4 and (s > 0).all()


def test_a_bend_at_the_hips_takes_the_head_or_the_knees_forward():
    rest = _poses(1, augmented=False)
    left, right = rest[:, skeleton.INDEX["left_hip"]], rest[:, skeleton.INDEX["right_hip"]]
    lateral, hips = torch.nn.functional.normalize(left - right, dim=-1), (left + right)[:, None] / 2
    bent = _turned(rest, UPPER, hips, lateral * 1.2)
    sitting = _turned(rest, LEGS, hips, -lateral * 1.2)
    head, knee = skeleton.INDEX["head"], skeleton.INDEX["left_knee"]
    assert bent[0, head, 1] < hips[0, 0, 1] - 0.5 and sitting[0, knee, 1] < hips[0, 0, 1] - 0.3


def test_observations_lose_keypoints_and_gain_noise():
    camera = random_views(_poses(500), torch.Generator().manual_seed(3))
    rays, present = observe(camera, torch.Generator().manual_seed(4))
    toe = skeleton.INDEX["left_toe"]
    assert 0.8 < present[:, 0].float().mean() < 1.0 and 0.3 < present[:, toe].float().mean() < 0.7
    assert not torch.allclose(rays, camera[..., :2] / camera[..., 2:])


def test_lift_gives_the_body_keypoints_and_needs_enough_of_them():
    keypoints = np.zeros((skeleton.NUM_KEYPOINTS, 3))
    keypoints[BODY] = [[500 + 10 * k, 300 + 40 * k, 1.0] for k in range(len(BODY))]
    cue = lift(keypoints, 1000.0, 1000, 2000, Lifter(LifterConfig(width=32, blocks=1)).eval())
    assert np.isfinite(cue[BODY]).all() and np.isnan(np.delete(cue, BODY, axis=0)).all()
    keypoints[BODY[4:], 2] = 0
    assert lift(keypoints, 1000.0, 1000, 2000, Lifter(LifterConfig(width=32, blocks=1))) is None


def test_a_short_training_run_learns_depth_and_writes_a_loadable_lifter(tmp_path):
    for split, n, seed in (("train", 2000, 0), ("val", 400, 1)):
        shard = tmp_path / "data" / split / "shard-00000"
        shard.mkdir(parents=True)
        keypoints = np.zeros((n, 1, skeleton.NUM_KEYPOINTS, 3), dtype=np.float32)
        keypoints[:, 0, BODY] = _poses(n, seed).numpy()
        np.save(shard / "keypoints.npy", keypoints)
    out = tmp_path / "lifter.pt"
    result = train(tmp_path / "data", 1200, 64, 2e-3, 1, 0, out, LifterConfig(width=64, blocks=1), "test",
                   validate_every=400, progress=False)
    assert result["best_val_pa_mpjpe_mm"] < 0.7 * result["curve"][0]["val_pa_mpjpe_mm"]
    assert result["best_val_pa_mpjpe_mm"] < result["val_mean_pose_pa_mpjpe_mm"]  # it reads the 2D input
    lifter = Lifter.load(out)
    assert lifter.config.width == 64 and not lifter.training
    assert torch.load(out, weights_only=True)["meta"]["command"] == "test"


@pytest.mark.parametrize("missing", ["train", "val"])
def test_training_without_a_split_names_it(tmp_path, missing):
    for split in ("train", "val"):
        if split != missing:
            (tmp_path / split / "shard-00000").mkdir(parents=True)
            np.save(tmp_path / split / "shard-00000" / "keypoints.npy",
                    np.zeros((1, 1, skeleton.NUM_KEYPOINTS, 3), dtype=np.float32))
    with pytest.raises(FileNotFoundError, match=f"no {missing} split"):
        train(tmp_path, 1, 2, 1e-3, 1, 0, tmp_path / "x.pt", LifterConfig(width=8, blocks=1), "test", progress=False)
