"""How the enrolled-exemplar benchmark scores a profile's exemplars against the poses
photographed."""

import numpy as np
import pytest

from benchmarks.enrolled_exemplars import FAILED_MM, main, pa_each_mm


def _rotated_scaled(poses: np.ndarray, angle: float, scale: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return scale * poses @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T + 0.3


def test_each_exemplar_is_scored_apart_so_one_wrong_pose_stands_out():
    rng = np.random.default_rng(0)
    truth = rng.normal(scale=0.3, size=(4, 16, 3))
    enrolled = _rotated_scaled(truth, 0.7, 1.1)  # placement and size do not count
    enrolled[2] = _rotated_scaled(rng.normal(scale=0.3, size=(16, 3)), 0.7, 1.1)  # another pose
    each = pa_each_mm(enrolled, truth)
    assert each.shape == (4,)
    assert np.all(np.delete(each, 2) < 1e-6) and each[2] > FAILED_MM


def test_a_trial_of_another_fit_setting_must_not_overwrite_the_results_the_tables_read(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--split", "val", "--set", "depth_sigma_cm=10"])
    assert stop.value.code == 2 and "--name" in capsys.readouterr().err
