"""How the front-end benchmark describes a detector's errors: lasting gross errors against
one-frame ones, and the offset of a keypoint placed elsewhere than its definition; and how
it is told which fine-tuned pair to report."""

import numpy as np
import pytest

from benchmarks.frontend import GROSS_PX, LASTING_FRAMES, gross_errors, images_pair, keypoint_errors, main


def _clip(gross_frames: list[int], frames: int = 20):
    """One clip whose left-view head keypoint is a gross error at `gross_frames`, at low confidence."""
    uv = np.zeros((1, frames, 2, 56, 2))
    detections = np.concatenate([uv, np.full((1, frames, 2, 56, 1), 0.8)], axis=-1)
    detections[0, gross_frames, 0, 0, :2] = 2 * GROSS_PX
    detections[0, gross_frames, 0, 0, 2] = 0.3
    return detections, uv, np.ones((1, frames, 2, 56), dtype=bool)


def test_a_run_of_gross_errors_counts_as_lasting_and_scattered_ones_do_not():
    lasting = gross_errors(*_clip(list(range(3, 3 + LASTING_FRAMES))))
    scattered = gross_errors(*_clip([1, 4, 7, 10, 13]))
    assert lasting[f"gross_in_runs_of_{LASTING_FRAMES}_frames"] == 1.0
    assert scattered[f"gross_in_runs_of_{LASTING_FRAMES}_frames"] == 0.0
    assert lasting["gross_of_detected"] == scattered["gross_of_detected"] == round(5 / (20 * 2 * 16), 4)
    assert lasting["confidence_gross"] == 0.3 and lasting["confidence_other"] == 0.8


def test_a_keypoint_placed_off_its_definition_shows_as_a_median_offset():
    frames = 30
    uv = np.full((1, frames, 2, 56, 2), 100.0)
    detections = np.concatenate([uv, np.full((1, frames, 2, 56, 1), 0.8)], axis=-1)
    detections[..., 8, 1] += 6.0  # left hip drawn 6 px lower in the image
    detections[:, 5:, :, 0, 2] = 0.0  # the head found in 10 views only: too few to say
    found = {"detections": detections, "uv": uv, "in_view": np.ones((1, frames, 2, 56), dtype=bool),
             "occluded": np.zeros((1, frames, 2, 56), dtype=bool)}
    rows = keypoint_errors(found)
    assert rows["left_hip"] == {"count": 60, "median_px": 6.0, "median_du_px": 0.0, "median_dv_px": 6.0}
    assert rows["right_hip"]["median_px"] == 0.0 and "head" not in rows


def test_a_pair_to_report_that_is_not_two_names_is_refused_before_any_work(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--data", "no-such-dir", "--images-pair", "body-student-images"])
    assert exit_.value.code == 2
    assert "give two checkpoint names, BODY,HAND" in capsys.readouterr().err


def test_a_pair_to_report_names_the_body_model_then_the_hand_model():
    assert images_pair("body-student-images, hand-student-images") == ("body-student-images", "hand-student-images")
