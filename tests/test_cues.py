import numpy as np

from enroll.cues import mean_cue


def _shape(seed: int) -> np.ndarray:
    cue = np.full((56, 3), np.nan)
    cue[:16] = np.random.default_rng(seed).normal(size=(16, 3))
    return cue


def test_cues_differing_only_in_centre_and_size_average_to_the_first():
    first = _shape(0)
    moved = first * 3.0 + np.array([1.0, -2.0, 5.0])
    assert np.allclose(mean_cue([first, moved])[:16], first[:16])


def test_the_mean_lies_between_two_shapes_and_keeps_the_first_s_centre_and_size():
    a, b = _shape(0), _shape(1)
    b[:16] *= np.sqrt(np.square(a[:16] - a[:16].mean(0)).sum(-1).mean() / np.square(b[:16] - b[:16].mean(0)).sum(-1).mean())
    b[:16] += a[:16].mean(0) - b[:16].mean(0)
    assert np.allclose(mean_cue([a, b])[:16], (a[:16] + b[:16]) / 2)


def test_a_keypoint_one_cue_lacks_is_unknown_in_the_mean():
    a, b = _shape(0), _shape(1)
    b[3] = np.nan
    out = mean_cue([a, b])
    assert np.isnan(out[3]).all() and np.isfinite(np.delete(out[:16], 3, axis=0)).all() and np.isnan(out[16:]).all()


def test_one_cue_is_its_own_mean_and_none_is_none():
    a = _shape(0)
    assert mean_cue([a]) is a and mean_cue([]) is None
