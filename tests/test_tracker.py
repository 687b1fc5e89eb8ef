"""The REWIND networks, diffusion and streaming inference (tiny configurations)."""

import numpy as np
import pytest
import torch

from body.identity import IdentityPrior, canonicalize
from synth.rig import default_rig
from tracker.checkpoint import load_checkpoint, save_checkpoint
from tracker.config import DenoiserConfig, DiffusionConfig
from tracker.diffusion import NoiseSchedule
from tracker.inference import Tracker
from tracker.networks import Denoiser

B, T = 2, 24


def tiny(**overrides) -> Denoiser:
    torch.manual_seed(0)
    config = DenoiserConfig(**{**dict(dim=32, graph_heads=2, temporal_heads=2, temporal_layers=1, window=4), **overrides})
    return Denoiser(config).eval()


def inputs(model: Denoiser, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    upper = torch.randn(B, T, 8, 3, generator=g) if model.config.part == "hand" else None
    return (torch.randn(B, T, model.count, 3, generator=g), torch.rand(B, T, 56, 12, generator=g),
            torch.randn(B, T, 23, generator=g), torch.full((B,), 700), upper)


def _styled(model: Denoiser) -> Denoiser:
    """AdaIN starts as a plain normalisation; give it weights as training would."""
    torch.manual_seed(1)
    for layer in model.temporal:
        for norm in (layer.norm1, layer.norm2):
            torch.nn.init.normal_(norm.style.weight, std=0.5)
    return model


def _prior(seed: int) -> IdentityPrior:
    rng = np.random.default_rng(seed)
    poses = rng.normal(scale=0.3, size=(10, 56, 3))
    return IdentityPrior(1.5 + 0.1 * seed, "anny", tuple("abcdef"), tuple(rng.random(6)), np.full(52, 0.1 + 0.01 * seed),
                         canonicalize(poses))


@torch.no_grad()
def test_the_output_at_a_frame_ignores_later_frames():
    model = tiny(temporal_layers=2)
    x, obs, cam, k, _ = inputs(model)
    full = model(x, obs, cam, k)[0]
    changed = obs.clone()
    changed[:, 10:] = torch.rand_like(changed[:, 10:])
    assert torch.allclose(model(x, changed, cam, k)[0][:, :10], full[:, :10], atol=1e-6)
    assert not torch.allclose(model(x, changed, cam, k)[0][:, 10:], full[:, 10:])
    cut = model(x[:, :10], obs[:, :10], cam[:, :10], k)[0]
    assert torch.allclose(cut, full[:, :10], atol=1e-5)


@torch.no_grad()
def test_history_beyond_the_window_changes_nothing_in_a_one_layer_model():
    model = tiny(window=4)
    x, obs, cam, k, _ = inputs(model)
    full = model(x, obs, cam, k)[0]
    older = x.clone()
    older[:, :15] = torch.randn_like(older[:, :15])  # more than 4 frames before frame 20
    assert torch.allclose(model(older, obs, cam, k)[0][:, 20:], full[:, 20:], atol=1e-6)
    assert not torch.allclose(model(older, obs, cam, k)[0][:, 15:19], full[:, 15:19])


@torch.no_grad()
def test_no_absolute_time_the_same_window_gives_the_same_output_anywhere():
    model = tiny(window=4)
    x, obs, cam, k, _ = inputs(model)
    shifted = model(x[:, 7:], obs[:, 7:], cam[:, 7:], k)[0]
    assert torch.allclose(shifted[:, 5:], model(x, obs, cam, k)[0][:, 12:], atol=1e-5)


@torch.no_grad()
def test_adain_changes_the_output_with_the_prior_and_only_then():
    model = _styled(tiny(prior="exemplar"))
    x, obs, cam, k, _ = inputs(model)
    a, b = (torch.as_tensor(_prior(s).exemplars, dtype=torch.float32)[None].expand(B, -1, -1, -1) for s in (0, 1))
    out_a, out_a2, out_b = (model(x, obs, cam, k, prior=p)[0] for p in (a, a.clone(), b))
    assert torch.equal(out_a, out_a2)
    assert (out_a - out_b).abs().max() > 1e-3
    # the exemplar set is order-free
    assert torch.allclose(model(x, obs, cam, k, prior=a.flip(1))[0], out_a, atol=1e-6)


@pytest.mark.parametrize("kind", ["height", "shape", "bones"])
@torch.no_grad()
def test_every_comparison_prior_conditions_through_the_same_adain_path(kind):
    model = _styled(tiny(prior=kind))
    x, obs, cam, k, _ = inputs(model)
    from tracker.inference import prior_input

    a, b = (prior_input(kind, _prior(s)).expand(B, *prior_input(kind, _prior(s)).shape[1:]) for s in (0, 1))
    assert (model(x, obs, cam, k, prior=a)[0] - model(x, obs, cam, k, prior=b)[0]).abs().max() > 1e-4


@torch.no_grad()
def test_the_frame_identity_path_lets_the_prior_reach_the_per_frame_estimate():
    model = _styled(tiny(prior="exemplar", frame_identity=True))
    x, obs, cam, k, _ = inputs(model)
    a, b = (torch.as_tensor(_prior(s).exemplars, dtype=torch.float32)[None].expand(B, -1, -1, -1) for s in (0, 1))
    # zero-initialised: until trained, the frame encoder ignores the prior
    assert torch.equal(model(x, obs, cam, k, prior=a)[1], model(x, obs, cam, k, prior=b)[1])
    torch.nn.init.normal_(model.frame_identity.weight, std=0.5)
    assert (model(x, obs, cam, k, prior=a)[1] - model(x, obs, cam, k, prior=b)[1]).abs().max() > 1e-3
    assert torch.equal(tiny(prior="exemplar")(x, obs, cam, k, prior=a)[1], tiny(prior="exemplar")(x, obs, cam, k, prior=b)[1])


@pytest.mark.parametrize("path", ["frame_identity", "exemplar_attention"])
def test_a_model_without_a_zero_initialised_path_fine_tunes_into_one_with_it_unchanged(tmp_path, path):
    from tracker.train import load_initial_weights

    plain = _styled(tiny(prior="exemplar"))
    save_checkpoint(tmp_path / "plain.pt", plain)
    grown = tiny(prior="exemplar", **{path: True})
    load_initial_weights(grown, tmp_path / "plain.pt")
    x, obs, cam, k, _ = inputs(plain)
    prior = torch.as_tensor(_prior(0).exemplars, dtype=torch.float32)[None].expand(B, -1, -1, -1)
    with torch.no_grad():
        assert torch.equal(grown(x, obs, cam, k, prior=prior)[0], plain(x, obs, cam, k, prior=prior)[0])
    with pytest.raises(ValueError, match="another model"):
        load_initial_weights(tiny(prior="exemplar", dim=64, **{path: True}), tmp_path / "plain.pt")


@torch.no_grad()
def test_exemplar_attention_lets_each_exemplar_reach_the_frames_as_a_set():
    model = tiny(prior="exemplar", exemplar_attention=True)
    x, obs, cam, k, _ = inputs(model)
    a, b = (torch.as_tensor(_prior(s).exemplars, dtype=torch.float32)[None].expand(B, -1, -1, -1) for s in (0, 1))
    # zero-initialised and AdaIN unstyled: until trained, the prior changes nothing
    assert torch.equal(model(x, obs, cam, k, prior=a)[0], model(x, obs, cam, k, prior=b)[0])
    torch.nn.init.normal_(model.temporal[0].exemplars.attention.out_proj.weight, std=0.5)
    out_a = model(x, obs, cam, k, prior=a)[0]
    assert (out_a - model(x, obs, cam, k, prior=b)[0]).abs().max() > 1e-3
    assert torch.allclose(model(x, obs, cam, k, prior=a.flip(1))[0], out_a, atol=1e-5), "order-free"
    # a withheld prior reads the learned null encoding, as a missing one does
    withheld = torch.ones(B, dtype=torch.bool)
    assert torch.allclose(model(x, obs, cam, k, prior=a, withheld=withheld)[0], model(x, obs, cam, k)[0], atol=1e-6)


def test_exemplar_attention_needs_the_exemplar_prior():
    with pytest.raises(ValueError, match="exemplar attention needs the exemplar prior"):
        DenoiserConfig(prior="height", exemplar_attention=True)


def test_a_model_fine_tunes_into_one_with_another_prior_whose_encoder_starts_fresh(tmp_path):
    from tracker.train import load_initial_weights

    exemplar = _styled(tiny(prior="exemplar", prior_dropout=0.3))
    save_checkpoint(tmp_path / "exemplar.pt", exemplar)
    bones = tiny(prior="bones", prior_dropout=0.3)
    untouched = {key: value.clone() for key, value in bones.state_dict().items()}
    load_initial_weights(bones, tmp_path / "exemplar.pt")
    for key, value in bones.state_dict().items():
        source = untouched if key.startswith("identity.encode.") else exemplar.state_dict()
        assert torch.equal(value, source[key]), key
    x, obs, cam, k, _ = inputs(exemplar)
    with torch.no_grad():  # with the prior withheld (its null feature) the two are one function
        assert torch.equal(bones(x, obs, cam, k)[0], exemplar(x, obs, cam, k)[0])
    with pytest.raises(ValueError, match="another model"):
        load_initial_weights(tiny(prior="none"), tmp_path / "exemplar.pt")


def test_a_checkpoint_rebuilds_the_model_from_its_file_alone(tmp_path):
    model = tiny(part="hand", prior="bones", prior_dropout=0.2)
    save_checkpoint(tmp_path / "m.pt", model, step=3, command="test")
    loaded, info = load_checkpoint(tmp_path / "m.pt")
    assert loaded.config == model.config and info["step"] == 3
    x, obs, cam, k, upper = inputs(model)
    prior = torch.full((B, 52), 0.2)
    with torch.no_grad():
        assert torch.equal(loaded(x, obs, cam, k, upper, prior)[0], model(x, obs, cam, k, upper, prior)[0])


def test_a_half_precision_checkpoint_is_smaller_and_loads_as_float32(tmp_path):
    model = tiny()
    save_checkpoint(tmp_path / "full.pt", model)
    save_checkpoint(tmp_path / "half.pt", model, half=True)
    assert (tmp_path / "half.pt").stat().st_size < 0.7 * (tmp_path / "full.pt").stat().st_size
    loaded, _ = load_checkpoint(tmp_path / "half.pt")
    for (name, p), q in zip(model.state_dict().items(), loaded.state_dict().values()):
        assert q.dtype == p.dtype and torch.allclose(q, p, rtol=1e-3, atol=1e-4), name


def test_the_head_height_reaches_a_model_that_takes_it_and_only_then():
    x, obs, cam, k, _ = inputs(tiny())
    higher = cam.clone()
    higher[..., 22] += 0.3  # the device 30 cm further above the floor
    with torch.no_grad():
        assert not torch.allclose(tiny()(x, obs, higher, k)[0], tiny()(x, obs, cam, k)[0])
        assert torch.equal(tiny(head_height=False)(x, obs, higher, k)[0], tiny(head_height=False)(x, obs, cam, k)[0])


def test_a_checkpoint_from_before_the_head_height_input_loads_without_it():
    old = {k: v for k, v in DenoiserConfig().to_dict().items() if k != "head_height"}
    assert DenoiserConfig.from_dict(old).head_height is False
    assert DenoiserConfig.from_dict(DenoiserConfig().to_dict()).head_height is True


def test_camera_features_end_with_the_device_height_above_the_floor():
    from tracker.features import camera_features, device_poses, local_frames

    rig = default_rig()
    poses = torch.eye(4).repeat(3, 2, 1, 1)
    poses[:, :, 2, 3] = torch.tensor([1.5, 1.6, 1.7])[:, None]
    features = camera_features(poses, local_frames(device_poses(poses, rig)))
    assert features.shape == (3, 23)
    assert torch.allclose(features[:, 22] - features[0, 22], torch.tensor([0.0, 0.1, 0.2]), atol=1e-6)


def test_each_sequence_of_an_evaluation_draws_its_own_sampling_noise():
    rig = default_rig()
    g = torch.Generator().manual_seed(3)
    detections = torch.rand(6, 2, 56, 3, generator=g) * torch.tensor([256.0, 256.0, 1.0])
    poses = torch.eye(4).repeat(6, 2, 1, 1)
    poses[:, :, 2, 3] = 1.7
    tracker = Tracker(tiny(), None, rig, body_steps=2, seed=0)
    runs = []
    for sequence in (0, 1, 0):
        tracker.reset(None, sequence=sequence)
        runs.append(tracker.run_offline(detections, poses))
    assert torch.equal(runs[0], runs[2]) and not torch.allclose(runs[0], runs[1])


def test_a_non_checkpoint_is_refused(tmp_path):
    torch.save({"weights": 1}, tmp_path / "x.pt")
    with pytest.raises(ValueError, match="not a REWIND checkpoint"):
        load_checkpoint(tmp_path / "x.pt")


def test_the_noise_schedule_runs_from_signal_to_noise():
    schedule = NoiseSchedule(DiffusionConfig())
    a = schedule.alpha_bar(torch.arange(0, 1001))
    assert a[0] == 1 and (a[1:] < a[:-1]).all() and a[-1] < 1e-3
    assert schedule.sample_steps(10) == [1000, 900, 800, 700, 600, 500, 400, 300, 200, 100]


def test_ddim_with_the_true_clean_signal_lands_on_it():
    schedule = NoiseSchedule()
    x0, noise = torch.randn(3, 16, 3), torch.randn(3, 16, 3)
    x = schedule.add_noise(x0, torch.full((3,), 1000), noise)
    for k, k_next in zip([1000, 500, 100], [500, 100, 0]):
        x = schedule.ddim_step(x, x0, k, k_next) if k_next else x0
    assert torch.allclose(x, x0)
    # an intermediate step keeps the same noise direction
    mid = schedule.ddim_step(schedule.add_noise(x0, torch.full((3,), 800), noise), x0, 800, 400)
    assert torch.allclose(mid, schedule.add_noise(x0, torch.full((3,), 400), noise), atol=1e-5)


@pytest.mark.parametrize("path", [None, "frame_identity", "exemplar_attention"])
def test_streaming_gives_the_same_keypoints_as_offline(path):
    rig = default_rig()
    body, hand = tiny(part="body", temporal_layers=2, prior="exemplar", **({path: True} if path else {})), tiny(part="hand")
    _styled(body)
    if path == "frame_identity":
        torch.nn.init.normal_(body.frame_identity.weight, std=0.5)
    if path == "exemplar_attention":
        for layer in body.temporal:
            torch.nn.init.normal_(layer.exemplars.attention.out_proj.weight, std=0.5)
    g = torch.Generator().manual_seed(3)
    detections = torch.rand(30, 2, 56, 3, generator=g) * torch.tensor([256.0, 256.0, 1.0])
    poses = torch.eye(4).repeat(30, 2, 1, 1)
    poses[:, :, :3, 3] = torch.tensor([0.0, 0.0, 1.7]) + 0.01 * torch.randn(30, 1, 3, generator=g)
    poses[:, 1, 0, 3] += 0.11
    tracker = Tracker(body, hand, rig, body_steps=4, hand_steps=2, seed=5)
    tracker.reset(_prior(0))
    streamed = tracker.run(detections, poses)
    tracker.reset(_prior(0))
    offline = tracker.run_offline(detections, poses)
    assert streamed.shape == (30, 56, 3)
    assert (streamed - offline).abs().max() < 1e-4
    tracker.reset(_prior(1))
    assert (tracker.run(detections, poses) - streamed).abs().max() > 1e-4, "the profile matters"


@pytest.mark.slow
def test_a_tiny_training_run_lowers_the_loss(anny_body, tmp_path):
    from synth.dataset import BenchmarkConfig, SplitConfig, build_dataset
    from tracker.config import TrainConfig
    from tracker.train import train

    config = BenchmarkConfig(name="tiny", mocap_fraction=0.0, splits={
        "train": SplitConfig(identities=2, first_identity_seed=0, clips_per_identity=1, clip_frames=40)})
    data = build_dataset(tmp_path / "data", config, progress=False)
    model = DenoiserConfig(part="body", dim=32, graph_heads=2, temporal_heads=2, window=4, prior="height")
    run = TrainConfig(data=str(data), window=20, batch_size=4, steps=60, learning_rate=2e-3, validate_every=20,
                      checkpoint_every=30)
    checkpoint = train(tmp_path / "run", model, run, progress=False)
    import json

    log = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [20, 40, 60]
    assert log[-1]["simple"] < log[0]["simple"]
    loaded, info = load_checkpoint(checkpoint)
    assert info["step"] == 60 and info["train_config"]["steps"] == 60 and "code_version" in info
    # resuming a finished run is a no-op that keeps the weights
    again = train(tmp_path / "run", model, run, progress=False)
    assert torch.equal(load_checkpoint(again)[0].head.weight, loaded.head.weight)


def test_upper_body_noise_changes_the_hand_models_condition_only_when_asked():
    from tracker.config import TrainConfig
    from tracker.train import training_losses

    model = tiny(part="hand")
    x, obs, cam, _, upper = inputs(model)
    batch = {"observations": obs, "camera": cam, "upper": upper, "prior": None, "target": x,
             "keypoints": torch.zeros(B, T, 56, 3), "frames": torch.eye(4).repeat(B, T, 1, 1)}

    def loss(noise_m: float) -> float:
        terms = training_losses(model, batch, NoiseSchedule(), TrainConfig(upper_noise_m=noise_m), 0,
                                generator=torch.Generator().manual_seed(0))
        return float(terms["simple"].detach())

    assert loss(0.0) == loss(0.0)
    assert loss(0.05) != loss(0.0)


def test_the_distilling_teacher_reads_the_true_upper_body_whatever_the_student_reads():
    from tracker.config import TrainConfig
    from tracker.train import training_losses

    student, teacher = tiny(part="hand"), tiny(part="hand", dim=64)
    x, obs, cam, _, upper = inputs(student)
    batch = {"observations": obs, "camera": cam, "prior": None, "target": x,
             "keypoints": torch.zeros(B, T, 56, 3), "frames": torch.eye(4).repeat(B, T, 1, 1)}

    def terms(student_upper, true_upper):
        out = training_losses(student, {**batch, "upper": student_upper, "true_upper": true_upper}, NoiseSchedule(),
                              TrainConfig(one_step=True), 0, teacher, generator=torch.Generator().manual_seed(0))
        return float(out["simple"].detach()), float(out["distill"].detach())

    predicted = upper + 0.1
    assert terms(predicted, upper)[0] == terms(predicted, predicted)[0]  # the student reads its own
    assert terms(predicted, upper)[1] != terms(predicted, predicted)[1]  # the teacher the true one


def test_a_distilling_teacher_reads_its_own_prior_when_the_student_has_another():
    from tracker.config import TrainConfig
    from tracker.train import training_losses

    student, teacher = tiny(prior="height"), _styled(tiny(prior="exemplar", dim=64))
    x, obs, cam, _, _ = inputs(student)
    heights = torch.full((B, 1), 1.7)
    batch = {"observations": obs, "camera": cam, "prior": heights, "target": x, "upper": None, "true_upper": None,
             "keypoints": torch.zeros(B, T, 56, 3), "frames": torch.eye(4).repeat(B, T, 1, 1)}

    def distill(seed: int) -> float:
        exemplars = torch.as_tensor(_prior(seed).exemplars, dtype=torch.float32)[None].expand(B, -1, -1, -1)
        out = training_losses(student, {**batch, "priors": {"height": heights, "exemplar": exemplars}},
                              NoiseSchedule(), TrainConfig(one_step=True, distill_target="one-step"), 0, teacher,
                              generator=torch.Generator().manual_seed(0))
        return float(out["distill"].detach())

    assert distill(0) == distill(0)
    assert distill(0) != distill(1)  # the teacher's target moves with the exemplars, not the heights


def test_enrolment_like_exemplars_reach_the_student_while_its_teacher_reads_the_true_ones():
    from tracker.config import TrainConfig
    from tracker.train import training_losses

    model = _styled(tiny(prior="exemplar"))
    x, obs, cam, _, _ = inputs(model)
    exemplars = torch.as_tensor(_prior(0).exemplars, dtype=torch.float32)[None].expand(B, -1, -1, -1)
    batch = {"observations": obs, "camera": cam, "prior": exemplars, "target": x, "upper": None, "true_upper": None,
             "keypoints": torch.zeros(B, T, 56, 3), "frames": torch.eye(4).repeat(B, T, 1, 1),
             "priors": {"exemplar": exemplars}}

    def distill(**noise) -> float:
        config = TrainConfig(one_step=True, distill_target="one-step", **noise)
        out = training_losses(model, batch, NoiseSchedule(), config, 0, model, generator=torch.Generator().manual_seed(0))
        return float(out["distill"].detach())

    # a model distilled from itself meets its own estimate, unless it reads other exemplars
    # than its teacher: the noise reaches the student only
    assert distill() < 1e-10
    assert distill(exemplar_noise_m=0.03, exemplar_rotation_deg=6.0, exemplar_swap=0.1) > 1e-7  # 1,000x that floor


def test_exemplar_noise_is_refused_for_a_model_without_exemplars(tmp_path):
    from tracker.config import DenoiserConfig, TrainConfig
    from tracker.train import train

    with pytest.raises(ValueError, match="exemplar prior"):
        train(tmp_path / "run", DenoiserConfig(prior="height"), TrainConfig(exemplar_swap=0.05))
    assert not (tmp_path / "run").exists()


def test_the_one_step_target_is_the_teachers_own_estimate_at_k_max_from_the_students_noise():
    from tracker.config import TrainConfig
    from tracker.train import training_losses

    model = tiny(part="hand")
    x, obs, cam, _, upper = inputs(model)
    batch = {"observations": obs, "camera": cam, "prior": None, "target": x, "upper": upper, "true_upper": upper,
             "keypoints": torch.zeros(B, T, 56, 3), "frames": torch.eye(4).repeat(B, T, 1, 1)}

    def distill(target: str) -> float:
        out = training_losses(model, batch, NoiseSchedule(), TrainConfig(one_step=True, distill_target=target), 0,
                              model, generator=torch.Generator().manual_seed(0))
        return float(out["distill"].detach())

    # a model distilled from itself meets its own one-step estimate exactly, but not its
    # denoising of its re-noised output
    assert distill("one-step") < 1e-10  # float rounding through the units' round trip
    assert distill("sds") > 1e-3
    with pytest.raises(ValueError, match="distill_target"):
        TrainConfig(distill_target="mean")


def test_a_cosine_decay_anneals_the_rate_to_zero_and_the_late_stage_scales_it_further():
    from tracker.config import LossWeights, TrainConfig

    late = LossWeights(late_fraction=0.1, late_lr_scale=0.1)
    constant = TrainConfig(steps=100, learning_rate=1e-3, losses=late)
    cosine = TrainConfig(steps=100, learning_rate=1e-3, lr_decay="cosine", losses=late)
    assert constant.learning_rate_at(0) == constant.learning_rate_at(89) == pytest.approx(1e-3)
    assert constant.learning_rate_at(90) == pytest.approx(1e-4)  # the late stage, the last 10 steps
    assert cosine.learning_rate_at(0) == pytest.approx(1e-3)
    assert cosine.learning_rate_at(50) == pytest.approx(5e-4)  # half-way down the half cosine
    assert cosine.learning_rate_at(89) < cosine.learning_rate_at(50)
    assert cosine.learning_rate_at(90) == pytest.approx(0.1 * 1e-3 * 0.5 * (1 + np.cos(0.9 * np.pi)))
    with pytest.raises(ValueError, match="lr_decay"):
        TrainConfig(lr_decay="linear")


@pytest.mark.slow
def test_a_run_stops_when_its_cpu_budget_is_spent_and_says_so(anny_body, tmp_path):
    import json

    from synth.dataset import BenchmarkConfig, SplitConfig, build_dataset
    from tracker.config import TrainConfig
    from tracker.convergence import read_records, training_state
    from tracker.train import train

    config = BenchmarkConfig(name="tiny", mocap_fraction=0.0, splits={
        "train": SplitConfig(identities=1, first_identity_seed=0, clips_per_identity=1, clip_frames=40),
        "val": SplitConfig(identities=1, first_identity_seed=9, clips_per_identity=1, clip_frames=20)})
    data = build_dataset(tmp_path / "data", config, progress=False)
    model = DenoiserConfig(part="body", dim=32, graph_heads=2, temporal_heads=2, window=4)
    run = TrainConfig(data=str(data), window=20, batch_size=2, steps=1000, validate_every=500, budget_hours=1e-9)
    checkpoint = train(tmp_path / "run", model, run, progress=False)
    assert load_checkpoint(checkpoint)[1]["step"] == 1  # the first step spends the budget
    records = read_records(tmp_path / "run" / "metrics.jsonl")
    assert len(records) == 1 and records[0]["train_seconds"] > 0
    assert training_state(records, budget_hours=1e-9)["state"] == "budget spent"
    assert json.loads((tmp_path / "run" / "metrics.jsonl").read_text().splitlines()[0])["step"] == 1


def test_a_separate_hand_model_ignores_the_upper_body():
    x, obs, cam, k, upper = inputs(tiny(part="hand"))
    moved = upper + 0.2
    separate = tiny(part="hand", upper_condition=False)
    with torch.no_grad():
        assert torch.equal(separate(x, obs, cam, k, moved)[0], separate(x, obs, cam, k, upper)[0])
        assert not torch.allclose(tiny(part="hand")(x, obs, cam, k, moved)[0], tiny(part="hand")(x, obs, cam, k, upper)[0])
