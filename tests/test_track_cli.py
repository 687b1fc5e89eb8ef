"""`rewind train`, `rewind distill` and `rewind track` on a tiny synthetic benchmark."""

import json

import numpy as np
import pytest

from body.keypoint_file import load_keypoints
from cli.main import main as rewind_main
from synth.dataset import BenchmarkConfig, SplitConfig, build_dataset

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def workspace(anny_body, tmp_path_factory):
    root = tmp_path_factory.mktemp("track")
    config = BenchmarkConfig(name="tiny", mocap_fraction=0.0, exemplar_clips=1, splits={
        "train": SplitConfig(identities=2, first_identity_seed=0, clips_per_identity=1, clip_frames=40),
        "val": SplitConfig(identities=1, first_identity_seed=50, clips_per_identity=1, clip_frames=20),
        "test_long": SplitConfig(identities=1, first_identity_seed=60, clips_per_identity=1, clip_frames=40)})
    build_dataset(root / "data", config, progress=False)
    clip = root / "clip"
    assert rewind_main(["synth", "clip", "--out", str(clip), "--seconds", "1", "--identity-seed", "9", "--no-render"]) == 0
    return root


def _train(workspace, *extra):
    flags = ["--data", str(workspace / "data"), "--steps", "4", "--window", "20", "--batch-size", "2",
             "--validate-every", "2"]
    return rewind_main(["train", "--size", "student", *flags, *extra])


def _student_checkpoints(workspace, folder):
    """A checkpoints folder holding a tiny body and hand model as the students."""
    import shutil

    checkpoints = workspace / folder
    checkpoints.mkdir()
    for name in ("body", "hand"):
        if not (workspace / name / "model.pt").exists():
            assert _train(workspace, "--out", str(workspace / name), "--part", name) == 0
        shutil.copy(workspace / name / "model.pt", checkpoints / f"{name}-student.pt")
    return checkpoints


def test_triangulation_tracks_a_clip_into_a_keypoint_file(workspace):
    out = workspace / "tri.json"
    assert rewind_main(["track", str(workspace / "clip"), "--out", str(out), "--model", "triangulate"]) == 0
    result = load_keypoints(out)
    assert result.keypoints.shape == (30, 56, 3) and np.isfinite(result.keypoints).all()


def test_mean_pose_writes_the_training_splits_mean_pose_with_its_provenance(workspace, capsys):
    from tracker.mean_pose_file import load_mean_pose

    out = workspace / "mean-pose.json"
    capsys.readouterr()
    assert rewind_main(["mean-pose", "--data", str(workspace / "data"), "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["height_m"] > 1.0
    pose = load_mean_pose(out)
    assert pose[0, 2] > pose[12, 2] + 1.0  # local frames are Z up: the head over the ankles
    payload = json.loads(out.read_text())
    assert payload["data_summary"]["train"]["clips"] == 2 and {"command", "code_version"} <= set(payload)


def test_mean_pose_of_a_folder_that_is_no_dataset_is_refused(tmp_path, capsys):
    assert rewind_main(["mean-pose", "--data", str(tmp_path), "--out", str(tmp_path / "m.json")]) == 2
    assert "not a dataset (no rig.json" in capsys.readouterr().err and not (tmp_path / "m.json").exists()


def test_a_trained_body_and_hand_cascade_tracks_with_a_profile(workspace, capsys):
    body, hand = workspace / "body", workspace / "hand"
    assert _train(workspace, "--out", str(body), "--part", "body", "--prior", "exemplar", "--prior-dropout", "0.5") == 0
    assert _train(workspace, "--out", str(hand), "--part", "hand") == 0
    log = [json.loads(line) for line in (body / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [2, 4] and "val_mpjpe_mm" in log[-1]
    out = workspace / "rewind.json"
    clip = workspace / "clip"
    argv = ["track", str(clip), "--out", str(out), "--model", str(body), "--hand-model", str(hand / "model.pt"),
            "--profile", str(clip / "gt.json"), "--json"]
    capsys.readouterr()
    assert rewind_main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 30 and load_keypoints(out).keypoints.shape == (30, 56, 3)


def test_distillation_makes_a_one_step_student(workspace):
    assert _train(workspace, "--out", str(workspace / "teacher"), "--part", "body") == 0
    student = workspace / "student"
    flags = ["--data", str(workspace / "data"), "--steps", "2", "--window", "20", "--batch-size", "2",
             "--validate-every", "2"]
    assert rewind_main(["distill", "--teacher", str(workspace / "teacher" / "model.pt"), "--out", str(student), *flags]) == 0
    import torch

    info = torch.load(student / "model.pt", weights_only=False)
    assert info["sample_steps"] == 1 and info["teacher"].endswith("model.pt") and info["train_config"]["one_step"]
    assert "distill" in json.loads((student / "metrics.jsonl").read_text().splitlines()[-1])


def test_tracking_without_keypoints_or_model_is_a_clear_error(workspace, capsys):
    assert rewind_main(["track", str(workspace / "clip"), "--out", str(workspace / "x.json"),
                        "--model", str(workspace / "nothing")]) == 2
    assert "no model.pt there" in capsys.readouterr().err
    assert rewind_main(["train", "--data", str(workspace / "missing"), "--out", str(workspace / "r")]) == 2
    assert "no train split" in capsys.readouterr().err


def test_the_benchmarks_write_their_tables_with_the_command(workspace):
    checkpoints = _student_checkpoints(workspace, "checkpoints")
    prefix = workspace / "table1"
    argv = ["benchmark", "table1", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "2", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    report = json.loads(prefix.with_suffix(".json").read_text())
    rows = rows_table1 = {r["method"]: r for r in report["rows"]}
    assert rows["REWIND (one-step student)"]["seeds"] == 2 and rows["Triangulation (per-frame)"]["seeds"] == 1
    assert rows["+ Height"]["missing"] == "no checkpoint"
    assert "rewind benchmark table1" in report["command"] and "| Method |" in prefix.with_suffix(".md").read_text()
    ablation = workspace / "ablation"
    argv = ["benchmark", "ablation", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "2", "--out", str(ablation)]
    assert rewind_main(argv) == 0
    rows = {r["method"]: r for r in json.loads(ablation.with_suffix(".json").read_text())["rows"]}
    assert rows["REWIND (distilled one-step student)"]["mpjpe_body"] == pytest.approx(
        rows_table1["REWIND (one-step student)"]["mpjpe_body"], abs=0.01)
    assert rows["Multi-Step (10-step teacher)"]["missing"] == "no checkpoint"
    assert rows["Mean pose (ignores the images)"]["mpjpe_body"] > 0  # beside every table's methods
    speed = workspace / "speed.json"
    assert rewind_main(["benchmark", "speed", "--checkpoints", str(checkpoints), "--frames", "20", "--out", str(speed)]) == 0
    assert json.loads(speed.read_text())["student"]["streaming_ms_per_frame_median"] > 0


def test_the_speed_benchmark_times_the_cascade_tracking_the_clips_person_and_held_to_their_bones(workspace, tmp_path):
    import shutil

    body = workspace / "speed-body"
    assert _train(workspace, "--out", str(body), "--part", "body", "--prior", "exemplar") == 0
    checkpoints = _student_checkpoints(workspace, "speed-checkpoints")
    shutil.copy(body / "model.pt", checkpoints / "body-student.pt")
    speed = tmp_path / "speed.json"
    assert rewind_main(["benchmark", "speed", "--checkpoints", str(checkpoints), "--frames", "20",
                        "--out", str(speed)]) == 0  # the default clip, samples/clip, names its person
    end_to_end = json.loads(speed.read_text())["end_to_end"]
    for stage in ("cascade", "cascade_profile", "cascade_held"):
        assert end_to_end[f"{stage}_ms_median"] > 0
    assert end_to_end["frames_per_s_held"] > 0 and end_to_end["total_held_ms_median"] > end_to_end["cascade_held_ms_median"]


def test_the_one_step_rows_sample_the_teachers_networks_once(workspace):
    import shutil

    from cli.benchmark_cmd import ONE_STEP_LABEL, ONE_STEP_TARGET

    checkpoints = _student_checkpoints(workspace, "one-step-checkpoints")
    for name in ("body-teacher", "hand-teacher", "hand-separate"):  # 10-step diffusion models
        shutil.copy(checkpoints / f"{name.split('-')[0]}-student.pt", checkpoints / f"{name}.pt")
    # the students distilled towards the one-step estimate, here the students themselves
    shutil.copy(checkpoints / "body-student.pt", checkpoints / "body-student-onestep-distilled.pt")
    for name in ("hand-student-separate-onestep-distilled", "hand-student-separate-annealed",
                 "hand-student-separate-teacher-size"):
        shutil.copy(checkpoints / "hand-student.pt", checkpoints / f"{name}.pt")
    prefix = workspace / "one-step-ablation"
    argv = ["benchmark", "ablation", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "1", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    rows = {r["method"]: r for r in json.loads(prefix.with_suffix(".json").read_text())["rows"]}
    ten, one = rows["Multi-Step (10-step teacher)"], rows["One step of the 10-step teacher (k = K, no distillation)"]
    assert one["mpjpe_body"] != pytest.approx(ten["mpjpe_body"], abs=1e-3)
    assert rows[ONE_STEP_LABEL]["mpjpe_body"] == pytest.approx(one["mpjpe_body"], abs=0.01)
    pair, student = rows[f"REWIND with both students {ONE_STEP_TARGET} (Sep. Body-Hand hands)"], rows[
        "REWIND (distilled one-step student)"]
    assert (pair["mpjpe_body"], pair["mpjpe_hand"]) == pytest.approx((student["mpjpe_body"], student["mpjpe_hand"]),
                                                                     abs=0.01)


def test_the_length_table_puts_the_mean_pose_beside_the_student_tracked_whole_and_in_pieces(workspace):
    checkpoints = _student_checkpoints(workspace, "length-checkpoints")
    prefix = workspace / "length"
    argv = ["benchmark", "length", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--seeds", "1", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    rows = json.loads(prefix.with_suffix(".json").read_text())["rows"]
    assert [r["method"] for r in rows] == ["Mean pose (ignores the images)", "REWIND student, 196-frame pieces",
                                           "REWIND student, 1960 frames whole"]
    assert all(r["mpjpe_body"] > 0 for r in rows) and rows[0]["training_seeds"] == 1


def test_the_exemplar_count_table_puts_the_mean_pose_beside_the_student_with_5_10_and_25(workspace):
    import shutil

    from cli.benchmark_cmd import TRACKED_CLIP_LABEL

    checkpoints = _student_checkpoints(workspace, "exemplar-checkpoints")
    body = workspace / "body-exemplar"
    assert _train(workspace, "--out", str(body), "--part", "body", "--prior", "exemplar") == 0
    shutil.copy(body / "model.pt", checkpoints / "body-student.pt")
    prefix = workspace / "exemplars"
    argv = ["benchmark", "exemplars", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "1", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    rows = json.loads(prefix.with_suffix(".json").read_text())["rows"]
    assert [r["method"] for r in rows] == ["Mean pose (ignores the images)", "REWIND student, no prior",
                                           *(f"+ Exemplar-dagger, {n} exemplars" for n in (5, 10, 25)),
                                           TRACKED_CLIP_LABEL]
    assert all(r["mpjpe_body"] > 0 for r in rows)


def test_the_exemplar_table_adds_the_student_with_the_identity_in_its_frame_encoder_when_shipped(workspace):
    import shutil

    from cli.benchmark_cmd import TRACKED_CLIP_LABEL

    checkpoints = _student_checkpoints(workspace, "framed-checkpoints")
    body = workspace / "body-framed"
    assert _train(workspace, "--out", str(body), "--part", "body", "--prior", "exemplar", "--frame-identity") == 0
    shutil.copy(body / "model.pt", checkpoints / "body-student-frame-identity.pt")
    prefix = workspace / "exemplars-framed"
    argv = ["benchmark", "exemplars", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "1", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    rows = [r["method"] for r in json.loads(prefix.with_suffix(".json").read_text())["rows"]]
    assert rows[-3:] == ["REWIND student, identity also in the frame encoder, no prior",
                         "+ Exemplar-dagger, 10 exemplars", TRACKED_CLIP_LABEL]


def test_rows_trained_with_two_seeds_report_their_mean_and_half_range(workspace):
    import shutil

    for seed in ("0", "1"):
        directory = workspace / f"seed{seed}"
        directory.mkdir()
        assert _train(workspace, "--out", str(workspace / f"body-{seed}"), "--part", "body", "--seed", seed) == 0
        shutil.copy(workspace / f"body-{seed}" / "model.pt", directory / "body-student.pt")
    prefix = workspace / "two-seeds"
    argv = ["benchmark", "table1", "--data", str(workspace / "data"), "--checkpoints", str(workspace / "seed0"),
            "--seed-checkpoints", str(workspace / "seed1"), "--split", "val", "--seeds", "1", "--out", str(prefix)]
    for name in ("seed0", "seed1"):
        if not (workspace / "hand" / "model.pt").exists():
            assert _train(workspace, "--out", str(workspace / "hand"), "--part", "hand") == 0
        shutil.copy(workspace / "hand" / "model.pt", workspace / name / "hand-student.pt")
    assert rewind_main(argv) == 0
    report = json.loads(prefix.with_suffix(".json").read_text())
    rows = {r["method"]: r for r in report["rows"]}
    assert rows["Triangulation (per-frame)"]["training_seeds"] == 1
    student = rows["REWIND (one-step student)"]
    assert student["training_seeds"] == 2 and student["mpjpe_body_half_range"] > 0
    assert "--seed-checkpoints" in report["command"] and " ± " in prefix.with_suffix(".md").read_text()


def test_a_body_model_without_its_hand_model_is_scored_on_the_body_alone(workspace):
    import shutil

    checkpoints = workspace / "body-only"
    checkpoints.mkdir()
    if not (workspace / "body" / "model.pt").exists():
        assert _train(workspace, "--out", str(workspace / "body"), "--part", "body") == 0
    shutil.copy(workspace / "body" / "model.pt", checkpoints / "body-student.pt")
    for table in ("table1", "ablation"):
        prefix = workspace / f"body-only-{table}"
        argv = ["benchmark", table, "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
                "--split", "val", "--seeds", "1", "--out", str(prefix)]
        assert rewind_main(argv) == 0
        rows = {r["method"]: r for r in json.loads(prefix.with_suffix(".json").read_text())["rows"]}
        student = rows[("REWIND (one-step student)" if table == "table1" else "REWIND (distilled one-step student)")
                       + " (body only: no hand model)"]
        assert student["mpjpe_body"] > 0 and "mpjpe_hand" not in student and "bone_err" not in student
        assert "n/a" in prefix.with_suffix(".md").read_text()
    # a row about the hand model needs it
    assert rows["Sep. Body-Hand (hands without the upper body, 10-step teacher)"]["missing"] == "no checkpoint"


def test_the_priors_table_compares_each_prior_in_the_regression_family(workspace):
    import shutil

    checkpoints = workspace / "regression"
    checkpoints.mkdir()
    for name, prior in (("body-nodiffusion", "exemplar"), ("body-nodiffusion-height", "height")):
        assert _train(workspace, "--out", str(workspace / name), "--part", "body", "--no-diffusion",
                      "--prior", prior, "--prior-dropout", "0.3") == 0
        shutil.copy(workspace / name / "model.pt", checkpoints / f"{name}.pt")
    prefix = workspace / "priors"
    argv = ["benchmark", "priors", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "2", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    rows = {r["method"].removesuffix(" (body only: no hand model)"): r
            for r in json.loads(prefix.with_suffix(".json").read_text())["rows"]}
    unconditioned, dagger = rows["No Diffusion, no prior"], rows["+ Exemplar-dagger (ground truth)"]
    assert unconditioned["seeds"] == 1 and rows["+ Height"]["seeds"] == 1  # regression draws no noise
    assert dagger["mpjpe_body"] != unconditioned["mpjpe_body"]  # the exemplars reach the model
    assert rows["+ Shape"]["missing"] == "no checkpoint"


def test_the_student_priors_table_sets_each_prior_beside_the_control_that_kept_the_exemplars(workspace):
    import shutil

    from cli.benchmark_cmd import ENROLMENT_NOISE, STUDENT_PRIORS

    checkpoints = workspace / "student-priors"
    checkpoints.mkdir()
    for name, prior, *path in (("exemplar", "exemplar"), ("height", "height"),
                               ("exemplar-attention", "exemplar", "--exemplar-attention")):
        run = workspace / f"student-prior-{name}"
        assert _train(workspace, "--out", str(run), "--part", "body", "--prior", prior, "--prior-dropout", "0.3",
                      *path) == 0
        shutil.copy(run / "model.pt", checkpoints / f"{STUDENT_PRIORS}-{name}.pt")
    # the same weights as the control's, so that its rows must repeat the control's
    shutil.copy(checkpoints / f"{STUDENT_PRIORS}-exemplar.pt", checkpoints / f"{ENROLMENT_NOISE}.pt")
    prefix = workspace / "student-priors-table"
    argv = ["benchmark", "student-priors", "--data", str(workspace / "data"), "--checkpoints", str(checkpoints),
            "--split", "val", "--seeds", "1", "--out", str(prefix)]
    assert rewind_main(argv) == 0
    rows = {r["method"].removesuffix(" (body only: no hand model)"): r
            for r in json.loads(prefix.with_suffix(".json").read_text())["rows"]}
    control = rows["REWIND student fine-tuned with its exemplars (the control), no prior"]
    assert rows["+ Height"]["mpjpe_body"] != control["mpjpe_body"]  # another model
    assert rows["+ Exemplar-dagger (ground truth)"]["mpjpe_body"] != control["mpjpe_body"]  # the control's exemplars
    assert rows["+ Bone lengths"]["missing"] == "no checkpoint"
    noisy = rows["+ Exemplar-dagger (ground truth), trained on enrolment-like exemplars"]
    assert noisy["mpjpe_body"] == rows["+ Exemplar-dagger (ground truth)"]["mpjpe_body"]
    attending = rows["+ Exemplar-dagger (ground truth), with exemplar attention"]
    assert attending["mpjpe_body"] != rows["REWIND student fine-tuned as the control with exemplar attention, no prior"][
        "mpjpe_body"]
    assert attending["mpjpe_body"] != rows["+ Exemplar-dagger (ground truth)"]["mpjpe_body"]  # its own weights
    held = workspace / "student-priors-held"
    assert rewind_main([*argv[:-1], str(held), "--only", "held"]) == 0
    report = json.loads(held.with_suffix(".json").read_text())
    assert "--only 'held'" in report["command"]
    held_rows = {r["method"].removesuffix(" (body only: no hand model)"): r for r in report["rows"][1:]}
    assert list(held_rows) == [m for m in rows if "held" in m]  # those rows alone, as the whole table has them
    assert all(r.get("mpjpe_body") == rows[m].get("mpjpe_body") for m, r in held_rows.items())


def test_exemplar_attention_without_the_exemplar_prior_is_refused_with_a_clear_error(workspace, capsys):
    assert _train(workspace, "--out", str(workspace / "refused"), "--part", "body", "--prior", "height",
                  "--exemplar-attention") != 0
    assert "exemplar attention needs the exemplar prior" in capsys.readouterr().err
    assert not (workspace / "refused" / "model.pt").exists()


def test_the_student_rows_run_the_pair_that_model_student_runs_where_the_folder_ships_it(tmp_path):
    from cli.benchmark_cmd import _student_names
    from tracker.pipeline import STUDENT_MODELS

    assert _student_names(tmp_path) == ("body-student", "hand-student")  # the synthetic-motion folder's
    (tmp_path / f"{STUDENT_MODELS[0]}.pt").write_bytes(b"")
    assert _student_names(tmp_path) == STUDENT_MODELS  # its hand model may be missing (a second seed's folder)
