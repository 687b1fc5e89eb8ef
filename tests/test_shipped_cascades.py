"""Which shipped checkpoints `rewind track`, the HTTP service and the streams run."""

from pathlib import Path

import numpy as np
import pytest

from body.clip import load_clip
from tracker.pipeline import SHIPPED, SYNTHETIC, ModelError, clip_detections, shipped_checkpoints

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "clip"


def test_the_student_tracking_images_is_the_pair_fine_tuned_on_the_front_ends_detections():
    assert shipped_checkpoints("student", "exemplar", "images") == (
        SHIPPED / "body-student-images-ego-real-motion.pt", SHIPPED / "hand-student-images.pt")


def test_the_onestep_cascade_tracking_images_is_its_pair_fine_tuned_on_the_front_ends_detections():
    from tracker.pipeline import shipped_cascade

    assert shipped_checkpoints("onestep", None, "images") == (
        SHIPPED / "body-teacher-images.pt", SHIPPED / "hand-separate-images.pt")
    onestep = shipped_cascade("onestep", "none", "images")
    assert (onestep.body_steps, onestep.hand_steps) == (1, 1) and not onestep.hand.config.upper_condition


def test_tracking_given_keypoints_takes_the_students_distilled_towards_the_one_step_estimate():
    from tracker.pipeline import shipped_cascade

    assert shipped_checkpoints("student", None, "keypoints") == (
        SHIPPED / "body-student-onestep-distilled.pt", SHIPPED / "hand-student-separate-teacher-size.pt")
    student = shipped_cascade("student", "exemplar")
    assert (student.body_steps, student.hand_steps) == (1, 1) and not student.hand.config.upper_condition
    assert shipped_checkpoints("teacher", "none", "images") == (
        SHIPPED / "body-teacher.pt", SHIPPED / "hand-teacher.pt")


def test_the_onestep_cascade_samples_the_teacher_body_and_the_hands_without_upper_body_once():
    from tracker.pipeline import shipped_cascade

    assert shipped_checkpoints("onestep", "exemplar", "keypoints") == (
        SHIPPED / "body-teacher.pt", SHIPPED / "hand-separate.pt")
    onestep = shipped_cascade("onestep", "none")
    assert (onestep.body_steps, onestep.hand_steps) == (1, 1) and not onestep.hand.config.upper_condition
    # the teacher's own cascade still takes the steps its files record
    assert shipped_cascade("teacher").body_steps == 10
    with pytest.raises(ModelError, match="takes the exemplar prior or none, not height"):
        shipped_checkpoints("onestep", "height")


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


def test_the_mean_pose_baseline_is_the_shipped_training_mean_and_takes_no_prior():
    from tracker.mean_pose_file import load_mean_pose
    from tracker.pipeline import MEAN_POSE, Baseline, shipped_cascade

    assert shipped_checkpoints("mean-pose", None) is None  # no network
    baseline = shipped_cascade("mean-pose")
    assert isinstance(baseline, Baseline) and np.array_equal(baseline.local_pose, load_mean_pose(MEAN_POSE))
    with pytest.raises(ModelError, match="the mean-pose baseline takes no identity prior"):
        shipped_cascade("mean-pose", "exemplar")


def test_the_mean_pose_baseline_ignores_what_the_cameras_see():
    from tracker.pipeline import shipped_cascade, track_clip

    clip = load_clip(SAMPLE)
    detections = clip_detections(clip, "keypoints")[0]
    baseline = shipped_cascade("mean-pose")
    tracked = track_clip(baseline, clip.rig, detections, clip.camera_poses)
    blind = track_clip(baseline, clip.rig, np.zeros_like(detections), clip.camera_poses)
    assert tracked.shape == (len(clip), 56, 3) and np.array_equal(tracked, blind)
    # one pose in every frame, carried with the device: its head-to-ankle span never changes
    span = np.linalg.norm(tracked[:, 0] - tracked[:, 13], axis=-1)
    assert np.ptp(span) < 1e-9 and 1.0 < span[0] < 2.0


def test_an_xz_compressed_checkpoint_loads_as_the_plain_file_does(tmp_path):
    import lzma

    import torch

    from tracker.checkpoint import load_checkpoint

    model, _ = load_checkpoint(SHIPPED / "perframe-joint.pt")
    packed = tmp_path / "packed.pt"
    packed.write_bytes(lzma.compress((SHIPPED / "perframe-joint.pt").read_bytes()))
    again, _ = load_checkpoint(packed)
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), again.state_dict().values()))
