"""Which shipped checkpoints `rewind track`, the HTTP service and the streams run."""

import pytest

from tracker.pipeline import SHIPPED, SYNTHETIC, ModelError, shipped_checkpoints


def test_the_student_tracking_images_is_the_pair_fine_tuned_on_the_front_ends_detections():
    assert shipped_checkpoints("student", "exemplar", "images") == (
        SHIPPED / "body-student-images.pt", SHIPPED / "hand-student-images.pt")


def test_tracking_given_keypoints_takes_the_student_trained_on_real_motion():
    assert shipped_checkpoints("student", None, "keypoints") == (
        SHIPPED / "body-student.pt", SHIPPED / "hand-student.pt")
    assert shipped_checkpoints("teacher", "none", "images") == (
        SHIPPED / "body-teacher.pt", SHIPPED / "hand-teacher.pt")


@pytest.mark.parametrize("prior", ["height", "shape", "bones"])
def test_the_scalar_priors_take_their_models_trained_on_synthetic_motion(prior):
    assert shipped_checkpoints("student", prior, "images") == (
        SYNTHETIC / f"body-student-{prior}.pt", SYNTHETIC / "hand-student.pt")


def test_the_per_frame_baseline_takes_no_hand_model_and_no_prior():
    assert shipped_checkpoints("perframe", None) == (SHIPPED / "perframe-joint.pt", None)
    with pytest.raises(ModelError, match="takes no identity prior"):
        shipped_checkpoints("perframe", "height")


def test_an_unknown_input_is_refused():
    with pytest.raises(ModelError, match="input 'video'"):
        shipped_checkpoints("student", None, "video")
