"""A hand model trained on the body model's own upper bodies (`rewind predict-upper`)."""

import json
import shutil

import numpy as np
import pytest
import torch

from body.cameras import load_rig
from synth.dataset import WindowDataset
from tracker.checkpoint import save_checkpoint
from tracker.config import DenoiserConfig
from tracker.networks import UPPER_BODY, Denoiser
from tracker.predicted_upper import predict_split_upper
from tracker.train import batch_inputs

pytestmark = pytest.mark.slow


def _body(path, seed: int):
    torch.manual_seed(seed)
    save_checkpoint(path, Denoiser(DenoiserConfig(part="body", dim=32, graph_heads=2, temporal_heads=2, window=4)),
                    sample_steps=2)
    return path


@pytest.fixture(scope="module")
def data(tiny_benchmark, tmp_path_factory):
    """A copy of the tiny benchmark with a random body model's upper bodies stored."""
    root = tmp_path_factory.mktemp("predicted") / "tiny"
    shutil.copytree(tiny_benchmark, root)
    record = predict_split_upper(root, "train", _body(root.parent / "body.pt", 0), progress=False)
    return root, record


def test_every_shard_gets_the_body_models_upper_body_of_each_clip(data):
    root, record = data
    for shard in sorted((root / "train").glob("shard-*")):
        predicted, truth = np.load(shard / "predicted_upper.npy"), np.load(shard / "keypoints.npy")
        assert predicted.shape == (len(truth), 24, len(UPPER_BODY), 3) and predicted.dtype == np.float32
        assert not np.allclose(predicted, truth[:, :, UPPER_BODY])  # an untrained model is far off
    saved = json.loads((root / "train" / "predicted_upper.json").read_text())
    assert saved == record and saved["upper_body_mpjpe_mm"] > 50


def test_a_hand_model_reads_the_predicted_upper_body_only_when_asked(data):
    root, _ = data
    rig = load_rig(root / "rig.json")
    batch = torch.utils.data.default_collate([WindowDataset(root, "train", window=16)[0]])
    hand = DenoiserConfig(part="hand", dim=32, graph_heads=2, temporal_heads=2, window=4)
    truth, predicted = batch_inputs(batch, rig, hand), batch_inputs(batch, rig, hand, upper_from="predicted")
    torch.testing.assert_close(truth["upper"], truth["true_upper"])
    torch.testing.assert_close(predicted["true_upper"], truth["upper"])
    assert not torch.allclose(predicted["upper"], truth["upper"])
    # the stored world points in the device's local axes, as the true upper body is
    from tracker.features import to_local
    torch.testing.assert_close(predicted["upper"], to_local(batch["predicted_upper"], predicted["frames"]))


def test_training_on_predicted_upper_bodies_needs_them_stored(tiny_benchmark):
    rig = load_rig(tiny_benchmark / "rig.json")
    batch = torch.utils.data.default_collate([WindowDataset(tiny_benchmark, "train", window=16)[0]])
    hand = DenoiserConfig(part="hand", dim=32, graph_heads=2, temporal_heads=2, window=4)
    with pytest.raises(ValueError, match="rewind predict-upper"):
        batch_inputs(batch, rig, hand, upper_from="predicted")


def test_a_split_with_some_shards_predicted_is_refused(data, tmp_path):
    root, _ = data
    partial = tmp_path / "partial"
    shutil.copytree(root, partial)
    next((partial / "train").glob("shard-*")).joinpath("predicted_upper.npy").unlink()
    with pytest.raises(ValueError, match="only 1 of 2 shards"):
        WindowDataset(partial, "train", window=16)


def test_upper_bodies_of_another_body_model_are_not_mixed_in(data, tmp_path):
    root, _ = data
    with pytest.raises(ValueError, match="another body model"):
        predict_split_upper(root, "train", _body(tmp_path / "other.pt", 1), progress=False)
