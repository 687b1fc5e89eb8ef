"""The heatmap networks: targets and decoding, crops, augmentation, the network and its
fused inference form, checkpoints and resumable training on a small frame set."""

import json

import numpy as np
import pytest
import torch

from body import skeleton
from vision import crops
from vision.augment import augment
from vision.checkpoint import load_checkpoint, save_checkpoint
from vision.config import EGO_NET, PHOTO_NET, HeatmapNetConfig, HeatmapTrainConfig
from vision.heatmaps import decode, gaussian_targets, to_cells, to_pixels
from vision.inference import Detector, fold_batchnorm
from vision.network import HeatmapNet

TINY = HeatmapNetConfig(input_size=(32, 32), decoder_widths=(16, 8, 8))


def test_decoding_a_gaussian_target_gives_back_its_sub_cell_position_and_full_confidence():
    cells = torch.tensor([[[10.3, 20.7], [31.55, 5.25], [0.0, 0.0]]])
    valid = torch.tensor([[True, True, False]])
    decoded = decode(gaussian_targets(cells, valid, (40, 48), sigma=1.5))
    assert torch.allclose(decoded[0, :2, :2], cells[0, :2], atol=0.05)
    assert (decoded[0, :2, 2] > 0.9).all()  # the peak cell holds nearly all of the maximum
    assert decoded[0, 2, 2] == 0  # an invalid keypoint's map is empty: no confidence


def test_cells_and_pixels_are_inverse_and_keep_pixel_centres():
    xy = torch.tensor([[0.0, 0.0], [7.5, 100.25]])
    assert torch.allclose(to_pixels(to_cells(xy)), xy)
    assert torch.allclose(to_cells(torch.tensor([0.5, 0.5])), torch.tensor([0.0, 0.0]))  # 2x2 block -> 1 cell


def test_a_crop_maps_its_box_onto_the_input_and_back():
    A = crops.crop_transform((200.0, 150.0), (90.0, 120.0), (192, 144), rotation_deg=12.0)
    assert np.allclose(crops.apply(A, np.array([200.0, 150.0])), [71.5, 95.5])
    points = np.array([[180.0, 120.0], [230.0, 190.0]])
    assert np.allclose(crops.apply(crops.invert(A), crops.apply(A, points)), points)
    assert np.isclose(np.linalg.norm(A[:, 0]), 144 / 90)  # box width fills the input width


def test_the_whole_image_crop_keeps_every_pixel_in_the_input():
    A = crops.whole_image(640, 480, (192, 144))
    corners = crops.apply(A, np.array([[0.0, 0.0], [639.0, 479.0], [0.0, 479.0]]))
    assert (corners >= -0.5).all() and (corners[:, 0] <= 143.5).all() and (corners[:, 1] <= 191.5).all()


def test_a_person_box_has_the_asked_aspect_and_covers_the_keypoints():
    xy = np.array([[100.0, 50.0], [140.0, 250.0], [0.0, 0.0]])
    centre, size = crops.person_box(xy, np.array([True, True, False]), aspect=4 / 3, margin=1.2)
    assert np.allclose(centre, [120.0, 150.0]) and np.isclose(size[1] / size[0], 4 / 3)
    assert size[1] == pytest.approx(240.0)


def test_scaling_a_crop_to_the_output_grid_agrees_with_the_heatmap_cells():
    A = crops.crop_transform((60.0, 80.0), (50.0, 50.0), (64, 64))
    point = np.array([[70.0, 75.0]])
    on_grid = crops.apply(crops.scaled(A, 0.5), point)
    assert np.allclose(on_grid, to_cells(torch.as_tensor(crops.apply(A, point))).numpy())


def test_augmentation_is_reproducible_stays_in_range_and_changes_the_images():
    images = torch.rand(4, 3, 16, 16)
    a = augment(images, torch.Generator().manual_seed(3))
    b = augment(images, torch.Generator().manual_seed(3))
    assert torch.equal(a, b) and a.shape == images.shape
    assert a.min() >= 0 and a.max() <= 1 and (a - images).abs().mean() > 0.01


@pytest.mark.parametrize("config", [EGO_NET, PHOTO_NET])
def test_the_network_gives_one_map_per_keypoint_at_half_resolution(config):
    out = HeatmapNet(config).eval()(torch.rand(2, 3, *config.input_size))
    h, w = config.output_size
    assert out["heatmaps"].shape == (2, skeleton.NUM_KEYPOINTS, h, w)
    assert ("depth" in out) == config.dense and ("mask" in out) == config.dense
    if config.dense:
        assert out["depth"].shape == out["mask"].shape == (2, 1, h, w)


def test_folding_batch_norm_into_the_convolutions_keeps_the_outputs():
    torch.manual_seed(0)
    model = HeatmapNet(TINY)
    for module in model.modules():  # non-trivial statistics, as after training
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
            module.weight.data.uniform_(0.5, 1.5)
    model.eval()
    x = torch.rand(3, 3, 32, 32)
    folded = fold_batchnorm(model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    with torch.no_grad():
        assert torch.allclose(model(x)["heatmaps"], folded(x)["heatmaps"], atol=1e-4)


def test_the_detector_reports_keypoints_in_the_pixels_of_the_images_it_was_given():
    model = HeatmapNet(TINY).eval()
    detector = Detector(model)
    images = (np.random.default_rng(0).random((2, 64, 64, 3)) * 255).astype(np.uint8)
    small = detector.prepare(images)
    with torch.no_grad():
        kp = decode(model(small)["heatmaps"])
    expected = (to_pixels(kp[..., :2]).numpy() + 0.5) * 2 - 0.5  # input is half the image's size
    assert np.allclose(detector.detect(images)[..., :2], expected, atol=1e-3)


def test_a_checkpoint_rebuilds_the_same_network(tmp_path):
    model = HeatmapNet(TINY).eval()
    save_checkpoint(tmp_path / "m.pt", model, note="x")
    loaded, info = load_checkpoint(tmp_path / "m.pt")
    x = torch.rand(1, 3, 32, 32)
    with torch.no_grad():
        assert torch.equal(model(x)["heatmaps"], loaded(x)["heatmaps"])
    assert loaded.config == TINY and info["note"] == "x"
    with pytest.raises(ValueError, match="not a heatmap-network checkpoint"):
        torch.save({"format": "other"}, tmp_path / "bad.pt")
        load_checkpoint(tmp_path / "bad.pt")


def _ego_frame_set(root, size=32, frames=6):
    """A frame set on disk in the `synth.frames` layout: noise images, random keypoints."""
    from body.cameras import save_rig
    from synth.rig import RigConfig, default_rig

    rng = np.random.default_rng(0)
    shard = root / "shard-00000"
    shard.mkdir(parents=True)
    np.save(shard / "images.npy", rng.integers(0, 255, (frames, 2, size, size, 3), dtype=np.uint8))
    np.save(shard / "uv.npy", rng.uniform(0, 2 * size - 1, (frames, 2, 56, 2)).astype(np.float32))
    np.save(shard / "in_view.npy", rng.random((frames, 2, 56)) < 0.9)
    np.save(shard / "occluded.npy", rng.random((frames, 2, 56)) < 0.2)
    save_rig(default_rig(RigConfig(width=2 * size, height=2 * size)), root / "rig.json")
    (root / "frames.json").write_text(json.dumps({"kind": "ego", "frame_set": {"size": size}, "frames": frames,
                                                  "code_version": "test"}))
    return root


def test_training_resumes_where_it_stopped_and_lands_on_the_same_weights(tmp_path):
    from vision.train import train

    data = str(_ego_frame_set(tmp_path / "frames"))
    config = HeatmapTrainConfig(kind="ego", data=data, val_data=data, steps=4, batch_size=4, warmup_steps=1,
                                checkpoint_every=2, val_every=2, threads=1)
    train(tmp_path / "whole", TINY, config, progress=False)
    train(tmp_path / "split", TINY, config, progress=False, stop_at=2)
    train(tmp_path / "split", TINY, config, progress=False)
    whole, _ = load_checkpoint(tmp_path / "whole" / "last.pt")
    split, info = load_checkpoint(tmp_path / "split" / "last.pt")
    for a, b in zip(whole.state_dict().values(), split.state_dict().values()):
        assert torch.allclose(a.float(), b.float(), atol=1e-6)
    assert info["step"] == 4 and info["data"]["train"]["frames"] == 6
    records = [json.loads(line) for line in (tmp_path / "whole" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records if "val" in r] == [2, 4]
    assert (tmp_path / "whole" / "best.pt").is_file()


def test_a_fine_tune_starts_from_the_init_networks_weights_and_refuses_another_architecture(tmp_path):
    from vision.train import train

    data = str(_ego_frame_set(tmp_path / "frames"))
    start = HeatmapNet(TINY)
    torch.nn.init.constant_(next(start.parameters()), 0.25)  # unlike any fresh network's
    save_checkpoint(tmp_path / "start.pt", start)
    config = HeatmapTrainConfig(kind="ego", data=data, steps=1, batch_size=2, lr=0.0, warmup_steps=1, threads=1,
                                init=str(tmp_path / "start.pt"))
    train(tmp_path / "tuned", TINY, config, progress=False)
    tuned, info = load_checkpoint(tmp_path / "tuned" / "best.pt")
    assert torch.equal(next(tuned.parameters()), next(start.parameters()))  # lr 0: the step moved nothing
    assert info["train_config"]["init"] == str(tmp_path / "start.pt")
    other = HeatmapNetConfig(input_size=(32, 32), decoder_widths=(8, 8, 8))
    with pytest.raises(ValueError, match="is not the one to train"):
        train(tmp_path / "other", other, config, progress=False)
