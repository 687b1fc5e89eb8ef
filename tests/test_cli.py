"""The command line, as a user meets it."""

import json
import subprocess
import sys

import numpy as np
import pytest

from body.keypoint_file import KeypointSequence, save_keypoints
from cli.enroll_cmd import main as enroll_main
from cli.main import main as rewind_main

EVALUATE_KEYS = {"mpjpe_body", "pa_mpjpe_body", "mpjpe_hand", "pa_mpjpe_hand", "bone_err", "foot_skate", "foot_height_err"}


def _json_out(capsys, argv):
    assert rewind_main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_rewind_body_builds_a_body_of_exactly_the_asked_height(anny_body, capsys):
    out = _json_out(capsys, ["body", "--height", "1.75", "--json"])
    assert out["height_m"] == pytest.approx(1.75, abs=0.003)
    assert len(out["names"]) == 56 and np.asarray(out["keypoints"]).shape == (56, 3)
    assert len(out["bone_lengths"]) == 52 and all(0 < v < 1 for v in out["bone_lengths"].values())


@pytest.mark.slow
def test_rewind_body_seed_and_gender_change_the_build_not_the_height(anny_body, capsys):
    a = _json_out(capsys, ["body", "--height", "1.62", "--seed", "4", "--json"])
    b = _json_out(capsys, ["body", "--height", "1.62", "--seed", "5", "--gender", "male", "--json"])
    assert a["height_m"] == pytest.approx(1.62, abs=0.003) and b["height_m"] == pytest.approx(1.62, abs=0.003)
    assert a["shape"] != b["shape"] and b["shape"]["gender"] == 0.0


def test_rewind_body_rejects_an_impossible_height(capsys):
    assert rewind_main(["body", "--height", "4.2"]) == 2
    assert "not a human standing height" in capsys.readouterr().err


@pytest.fixture
def gt_file(skeleton_sequence, tmp_path):
    path = tmp_path / "gt.json"
    save_keypoints(path, KeypointSequence.from_keypoints(skeleton_sequence))
    return path


def test_evaluate_prints_every_metric_in_mm(gt_file, skeleton_sequence, tmp_path, capsys):
    pred = tmp_path / "pred.json"
    save_keypoints(pred, KeypointSequence.from_keypoints(skeleton_sequence + [0.0, 0.0, 0.01]))
    out = _json_out(capsys, ["evaluate", "--pred", str(pred), "--gt", str(gt_file), "--json"])
    assert EVALUATE_KEYS <= set(out)
    assert out["mpjpe_body"] == pytest.approx(10.0, abs=1e-3) and out["mpjpe_hand"] == pytest.approx(0.0, abs=1e-3)


def test_evaluate_refuses_sequences_of_different_lengths(gt_file, skeleton_sequence, tmp_path, capsys):
    pred = tmp_path / "pred.json"
    save_keypoints(pred, KeypointSequence.from_keypoints(skeleton_sequence[:7]))
    assert rewind_main(["evaluate", "--pred", str(pred), "--gt", str(gt_file)]) == 2
    assert "has 7 frames" in capsys.readouterr().err


def test_evaluate_refuses_a_file_with_other_keypoint_names(gt_file, tmp_path, capsys):
    data = json.loads(gt_file.read_text())
    data["names"][5] = "right_hand"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert rewind_main(["evaluate", "--pred", str(bad), "--gt", str(gt_file)]) == 2
    assert "unknown keypoint name 'right_hand'" in capsys.readouterr().err


def _help(module: str, *argv: str) -> str:
    out = subprocess.run([sys.executable, "-m", module, *argv, "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_console_scripts_explain_themselves():
    assert "COMMAND" in _help("cli.main") and "--pred" in _help("cli.main", "evaluate")
    enroll_help = _help("cli.enroll_cmd")
    for flag in ("--photos", "--height", "--name", "--store", "--json", "--report", "--body-model"):
        assert flag in enroll_help


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--photos", "/nonexistent", "--height", "1.7"], "not a folder"),
        (["--photos", "{empty}", "--height", "1.7"], "no photos found"),
        (["--photos", "{empty}", "--height", "7"], "between 0.5 and 2.5"),
    ],
)
def test_enroll_rejects_bad_input_with_a_specific_message(argv, message, tmp_path, capsys):
    argv = [a.replace("{empty}", str(tmp_path)) for a in argv]
    assert enroll_main(argv) == 2
    assert message in capsys.readouterr().err
