"""The enrolment benchmarks' helpers: the real-photo cue study's blended cue and the
`--set` overrides of the fit's configuration."""

import numpy as np
import pytest

from benchmarks import fit_overrides
from benchmarks.enrolment_real import LIMBS, OURS, blended_cue, pa_mpjpe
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


def test_set_overrides_take_the_field_s_type_and_refuse_unknown_names_and_bad_values():
    assert fit_overrides(["w_3d=0.3", "starts=8"]) == {"w_3d": 0.3, "starts": 8}
    assert isinstance(fit_overrides(["starts=8"])["starts"], int)
    with pytest.raises(SystemExit, match="w_nothing"):
        fit_overrides(["w_nothing=1"])
    with pytest.raises(SystemExit, match="expected NAME=VALUE"):
        fit_overrides(["w_3d"])
    with pytest.raises(SystemExit, match="starts takes an integer"):
        fit_overrides(["starts=many"])
