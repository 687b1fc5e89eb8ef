"""Calibrating a body model's bone hold on held-out clips (`rewind calibrate-hold`)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tracker.bone_lengths import BoneHold
from tracker.checkpoint import load_checkpoint, save_checkpoint
from tracker.config import DenoiserConfig
from tracker.hold_calibration import SOFTNESS_GRID_M
from tracker.networks import Denoiser

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]


def _body(path: Path, prior: str) -> Path:
    torch.manual_seed(0)
    save_checkpoint(path, Denoiser(DenoiserConfig(part="body", dim=32, graph_heads=2, temporal_heads=2, window=4,
                                                  prior=prior)), sample_steps=1)
    return path


def _calibrate(model: Path, data: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", "calibrate-hold", "--model", str(model), "--data",
                           str(data), "--split", "train", "--seeds", "1", *extra],
                          capture_output=True, text=True, cwd=REPO)


def test_the_hold_measured_is_stored_in_the_checkpoint_beside_unchanged_weights(tiny_benchmark, tmp_path):
    model = _body(tmp_path / "body.pt", "exemplar")
    before, _ = load_checkpoint(model)
    result = _calibrate(model, tiny_benchmark, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    after, payload = load_checkpoint(model)
    assert all(torch.equal(a, b) for a, b in zip(before.state_dict().values(), after.state_dict().values()))
    assert isinstance(after.bone_hold, BoneHold) and after.bone_hold.softness_m in SOFTNESS_GRID_M
    assert list(payload["bone_hold"]["calibration"]["joint_error_mm"].values()) == pytest.approx(
        [e * 1000 for e in after.bone_hold.joint_error_m], abs=0.01)
    held = {k: v for k, v in report["calibration"]["pa_mpjpe_body_mm"].items() if k.startswith("held")}
    assert held[f"held, softness {after.bone_hold.softness_m * 1000:g} mm"] == min(held.values())


def test_a_model_whose_prior_gives_no_lengths_is_refused_and_left_as_it_was(tiny_benchmark, tmp_path):
    model = _body(tmp_path / "height.pt", "height")
    stored = model.read_bytes()
    result = _calibrate(model, tiny_benchmark)
    assert result.returncode != 0 and "prior gives lengths" in result.stderr
    assert model.read_bytes() == stored


def test_a_split_the_dataset_lacks_is_named(tiny_benchmark, tmp_path):
    result = subprocess.run([sys.executable, "-m", "cli.main", "calibrate-hold", "--model",
                             str(_body(tmp_path / "b.pt", "exemplar")), "--data", str(tiny_benchmark)],
                            capture_output=True, text=True, cwd=REPO)
    assert result.returncode != 0 and "no val split" in result.stderr
