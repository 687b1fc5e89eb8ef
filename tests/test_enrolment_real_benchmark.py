"""The enrolment benchmarks' helpers: the real-photo cue study's blended cue, the flip
oracle's limb flips and the `--set` overrides of the fit's configuration."""

import numpy as np
import pytest

from benchmarks import fit_overrides
from benchmarks.enrolment_real import LIMBS, OURS, SEGMENTS, blended_cue, flipped_cue, pa_mpjpe
from body import skeleton


def _truth_and_cue(rng):
    truth = rng.normal(size=(17, 3)) * 0.3 + [0.0, 0.0, 3.0]
    cue = np.full((skeleton.NUM_KEYPOINTS, 3), np.nan)
    ours = OURS + [skeleton.INDEX["neck"]]
    cue[ours] = (truth[list(LIMBS) + [1]] + rng.normal(size=(13, 3)) * 0.1) * 0.5  # off, and at another size
    return truth, cue


def test_the_blended_cue_runs_from_the_truth_to_the_front_end_s_landmarks():
    truth, mediapipe = _truth_and_cue(np.random.default_rng(0))
    limbs = list(LIMBS)
    assert np.allclose(blended_cue(mediapipe, truth, 0.0)[OURS], truth[limbs])
    errors = [pa_mpjpe(blended_cue(mediapipe, truth, b)[OURS], truth[limbs]) for b in (0.0, 0.5, 1.0)]
    assert errors[0] < 1e-6 < errors[1] < errors[2]
    # blend 1 is MediaPipe's shape: the same error as its raw landmarks after Procrustes
    assert errors[2] == pytest.approx(pa_mpjpe(mediapipe[OURS], truth[limbs]), abs=1e-6)
    assert np.isnan(blended_cue(mediapipe, truth, 0.5)[skeleton.INDEX["head"]]).all()


def test_a_flipped_limb_keeps_its_image_and_bone_lengths_and_reaches_the_other_way_in_depth():
    rng = np.random.default_rng(1)
    cue = rng.normal(size=(skeleton.NUM_KEYPOINTS, 3)) * 0.3 + [0.0, 0.0, 3.0]
    i = skeleton.INDEX
    upper_arm = [name for name, _ in SEGMENTS].index("left_shoulder")
    flips = tuple(int(k == upper_arm) for k in range(len(SEGMENTS)))
    out = flipped_cue(cue, flips)
    assert np.allclose(out[:, :2], cue[:, :2])  # the same image, seen along the depth axis
    moved = [i["left_elbow"], i["left_wrist"]]
    assert np.allclose(np.delete(out, moved, axis=0), np.delete(cue, moved, axis=0))
    shoulder, elbow, wrist = (i[f"left_{k}"] for k in ("shoulder", "elbow", "wrist"))
    assert out[elbow, 2] - out[shoulder, 2] == pytest.approx(-(cue[elbow, 2] - cue[shoulder, 2]))
    for a, b in ((shoulder, elbow), (elbow, wrist)):
        assert np.linalg.norm(out[a] - out[b]) == pytest.approx(np.linalg.norm(cue[a] - cue[b]))
    assert np.allclose(flipped_cue(out, flips), cue)


def test_set_overrides_take_the_field_s_type_and_refuse_unknown_names_and_bad_values():
    assert fit_overrides(["w_3d=0.3", "starts=8"]) == {"w_3d": 0.3, "starts": 8}
    assert isinstance(fit_overrides(["starts=8"])["starts"], int)
    with pytest.raises(SystemExit, match="w_nothing"):
        fit_overrides(["w_nothing=1"])
    with pytest.raises(SystemExit, match="expected NAME=VALUE"):
        fit_overrides(["w_3d"])
    with pytest.raises(SystemExit, match="starts takes an integer"):
        fit_overrides(["starts=many"])
