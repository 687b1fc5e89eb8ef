"""`rewind track` refuses what would silently give a wrong answer, and says what to do."""

import json
from pathlib import Path

import numpy as np
import pytest

from body import skeleton
from body.keypoint_file import load_keypoints
from cli.main import main as rewind_main
from tracker.pipeline import MODELS

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "clip"
CHECKPOINTS = Path(__file__).resolve().parents[1] / "tracker" / "checkpoints" / "real-motion"


def _track(tmp_path, *flags):
    return rewind_main(["track", str(SAMPLE), "--out", str(tmp_path / "result.json"), "--input", "keypoints", *flags])


def test_a_body_model_without_a_hand_model_is_refused(tmp_path, capsys):
    assert _track(tmp_path, "--model", str(CHECKPOINTS / "body-student-images.pt")) == 2
    err = capsys.readouterr().err
    assert "is a body model: give its hand model with --hand-model" in err and "--no-hands" in err
    assert not (tmp_path / "result.json").exists()


def test_no_hands_tracks_the_body_and_evaluate_reports_no_hand_metrics(tmp_path, capsys):
    assert _track(tmp_path, "--model", str(CHECKPOINTS / "body-student-images.pt"), "--no-hands") == 0
    keypoints = load_keypoints(tmp_path / "result.json").keypoints
    hands = [list(h) for h in skeleton.HANDS]
    assert np.allclose(keypoints[:, hands[0]], keypoints[:, hands[0][:1]])  # fingers on the wrist
    capsys.readouterr()
    assert rewind_main(["evaluate", "--pred", str(tmp_path / "result.json"), "--gt", str(SAMPLE / "gt.json"),
                        "--json"]) == 0
    out = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert out["mpjpe_hand"] is None and out["pa_mpjpe_hand"] is None and out["mpjpe_body"] > 0
    assert "no finger keypoints" in out["undefined"]["pa_mpjpe_hand"] and set(out["undefined"]) == {
        "mpjpe_hand", "pa_mpjpe_hand", "bone_err"}


def test_a_prior_with_no_profile_to_condition_on_is_refused(tmp_path, capsys):
    assert _track(tmp_path, "--prior", "exemplar") == 2
    assert "--prior exemplar: there is no profile to condition on" in capsys.readouterr().err


@pytest.mark.parametrize("name, hint", [
    ("body-student-onestep-distilled", "body-student-onestep-distilled is what --model student runs"),
    ("body-student", "give the shipped checkpoint by its path"),
    ("body-student-images-ego-real-motion",
     "body-student-images-ego-real-motion is what --model student --input images runs"),
    ("body-student-images", "give the shipped checkpoint by its path"),
    ("body-teacher", "body-teacher is what --model teacher runs"),
    ("body-teacher-images", "body-teacher-images is what --model onestep --input images runs"),
    ("body-teacher-height", "body-teacher-height is what --model teacher --prior height runs"),
    ("perframe-joint", "perframe-joint is what --model perframe runs"),
    ("hand-student", "hand-student is a hand model: --hand-model"),
])
def test_a_shipped_checkpoint_named_as_a_model_gets_the_flags_that_run_it(tmp_path, capsys, name, hint):
    assert _track(tmp_path, "--model", name) == 2
    err = capsys.readouterr().err
    assert f"name a shipped model: {', '.join(MODELS)})" in err and hint in err


def test_a_hand_model_beside_a_shipped_cascade_is_refused(tmp_path, capsys):
    assert _track(tmp_path, "--model", "student", "--hand-model", str(CHECKPOINTS / "hand-teacher.pt")) == 2
    assert "--hand-model: --model student comes with its own" in capsys.readouterr().err


def test_the_mean_pose_baseline_tracks_and_refuses_a_profile_and_hand_flags(tmp_path, capsys):
    assert _track(tmp_path, "--model", "mean-pose") == 0
    assert load_keypoints(tmp_path / "result.json").keypoints.shape[1:] == (56, 3)
    (tmp_path / "result.json").unlink()
    assert _track(tmp_path, "--model", "mean-pose", "--profile", str(SAMPLE / "gt.json")) == 2
    assert "--model mean-pose takes no identity prior" in capsys.readouterr().err
    assert _track(tmp_path, "--model", "mean-pose", "--no-hands") == 2
    assert "--no-hands: --model mean-pose has no network" in capsys.readouterr().err
    assert not (tmp_path / "result.json").exists()


def test_hold_bone_lengths_draws_the_bones_to_the_profile_s_exemplar_lengths_and_needs_a_profile(tmp_path, capsys):
    from tracker.bone_lengths import BONES, person_bone_lengths

    parents, children = (list(side) for side in zip(*BONES))
    expected = person_bone_lengths("exemplar", load_keypoints(SAMPLE / "gt.json").identity)
    off = []
    for hold in ([], ["--hold-bone-lengths"]):
        assert _track(tmp_path, "--profile", str(SAMPLE / "gt.json"), *hold) == 0
        keypoints = load_keypoints(tmp_path / "result.json").keypoints
        off.append(np.abs(np.linalg.norm(keypoints[:, children] - keypoints[:, parents], axis=-1) - expected).mean())
    # the shipped model's calibrated hold: lengths drawn most of the way, not set exactly
    assert 0 < off[1] < off[0] / 2
    assert _track(tmp_path, "--hold-bone-lengths") == 2
    assert "--hold-bone-lengths takes the lengths from a profile" in capsys.readouterr().err
    assert _track(tmp_path, "--profile", str(SAMPLE / "gt.json"), "--prior", "height", "--hold-bone-lengths") == 2
    assert "--prior exemplar or bones" in capsys.readouterr().err
