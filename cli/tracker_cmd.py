"""`rewind train`, `rewind distill`, `rewind predict-upper`, `rewind calibrate-hold`, `rewind mean-pose` and
`rewind track`."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from cli.common import CommandError, print_json
from tracker.config import DISTILL_TARGETS, LR_DECAYS, PRIORS

# Sizes that train on a laptop CPU; the paper's sizes stay available.
SIZES = {
    "teacher": dict(dim=64, graph_blocks=2, graph_heads=4, temporal_layers=2, temporal_heads=4, window=20),
    "student": dict(dim=32, graph_blocks=1, graph_heads=2, temporal_layers=1, temporal_heads=2, window=8),
    "paper-teacher": dict(dim=512, graph_blocks=3, graph_heads=4, temporal_layers=3, temporal_heads=4, window=20),
    "paper-student": dict(dim=256, graph_blocks=1, graph_heads=2, temporal_layers=1, temporal_heads=2, window=8),
}


def _training_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default="data/synthetic", metavar="DIR", help="a dataset from `rewind synth dataset`")
    p.add_argument("--out", required=True, metavar="RUN_DIR", help="run folder: model.pt, metrics.jsonl (resumes)")
    p.add_argument("--steps", type=int, default=3000, help="optimiser steps (default 3000)")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--window", type=int, default=50, help="frames per training window (default 50, as the paper)")
    p.add_argument("--lr", type=float, default=5e-4, help="Adam learning rate (the paper's 5e-5 suits 2M steps)")
    p.add_argument("--lr-decay", choices=LR_DECAYS, default="constant",
                   help="learning-rate schedule: constant (default), or cosine, a half cosine from --lr to 0 over "
                        "the planned --steps (a fine-tune's annealed end)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--validate-every", type=int, default=250, metavar="N")
    p.add_argument("--budget-hours", type=float, metavar="H",
                   help="stop after H hours of training, counted over every resumption (plan --steps to fit it: "
                        "the raised late loss weights belong to the last 0.5%% of the planned steps)")
    p.add_argument("--upper-noise", type=float, default=0.0, metavar="M",
                   help="hand model: train on its true upper body plus an offset of this std (metres) per window "
                        "and keypoint, like the body model's errors in the cascade (default 0: the true upper body)")
    p.add_argument("--exemplar-noise", metavar="NOISE.json",
                   help="an exemplar model: train on its exemplars as enrolment gives them, corrupted by the noise "
                        "model fitted to enrolment that this file holds (`python -m benchmarks.enrolment_noise "
                        "--out NOISE.json`; default: the true poses, as the paper)")
    p.add_argument("--upper-from", choices=("truth", "predicted"), default="truth",
                   help="hand model: the upper body it is conditioned on in training and validation, the true one "
                        "(the paper) or the body model's own, stored with the data by `rewind predict-upper`")
    p.add_argument("--init", metavar="MODEL.pt",
                   help="fine-tune: start from this checkpoint's weights (the same model, or the same without "
                        "--frame-identity or --exemplar-attention)")
    p.add_argument("--frame-identity", action="store_true",
                   help="a model with a prior: the identity feature also enters the frame encoder, not only the "
                        "temporal layers' AdaIN")
    p.add_argument("--exemplar-attention", action="store_true",
                   help="an exemplar model: each temporal layer also attends from every frame to the exemplars one "
                        "by one, besides AdaIN's max-pooled feature (so a frame can take posture from the exemplar "
                        "it resembles)")


def add_parser(sub) -> None:
    train = sub.add_parser(
        "train",
        help="train a REWIND denoiser (body, hand or joint) on the synthetic benchmark",
        description=(
            "DDPM training with x0 prediction (K = 1000) and the paper's losses L_simple + 300 L_vel + "
            "100 L_foot + L_frame, raised at the end. Checkpoints every few hundred steps and resumes "
            "from them; validation MPJPE goes to metrics.jsonl. Multi-GPU: launch with torchrun."
        ),
        epilog="Example: rewind train --part body --size teacher --prior exemplar --prior-dropout 0.3 --out runs/body",
    )
    train.add_argument("--part", choices=("body", "hand", "joint"), default="body")
    train.add_argument("--size", choices=tuple(SIZES), default="teacher")
    train.add_argument("--no-upper-body", action="store_true",
                       help="hand model only: no upper-body condition (the supplement's Sep. Body-Hand variant)")
    train.add_argument("--dim", type=int, metavar="D", help="feature width in place of the size's (for size studies)")
    train.add_argument("--prior", choices=PRIORS, default="none")
    train.add_argument("--prior-dropout", type=float, default=0.0, metavar="P",
                       help="withhold the prior from this share of windows, so one model runs with or without it")
    train.add_argument("--one-step", action="store_true", help="train at k = K only (one-step model without distillation)")
    train.add_argument("--no-diffusion", action="store_true", help="plain regression (the No Diffusion ablation)")
    train.add_argument("--per-frame", action="store_true",
                       help="the per-frame regression baseline (no temporal context; use with --part joint)")
    _training_flags(train)
    train.set_defaults(run=run_train)

    distill = sub.add_parser(
        "distill",
        help="distill a teacher into a one-step student (SDS, or towards its one-step estimate)",
        description=(
            "Train a one-step student at k = K with the teacher's losses plus the SDS distillation "
            "loss: the student's output, re-noised to a small step, is denoised by the frozen teacher "
            "under the same observations, and the student is pulled towards that."
        ),
        epilog="Example: rewind distill --teacher runs/body/model.pt --out runs/body-student",
    )
    distill.add_argument("--teacher", required=True, metavar="MODEL.pt")
    distill.add_argument("--size", choices=tuple(SIZES), default="student")
    distill.add_argument("--dim", type=int, metavar="D", help="feature width in place of the size's (for size studies)")
    distill.add_argument("--distill-target", choices=DISTILL_TARGETS, default="sds",
                         help="sds (default, the paper): the teacher's denoising of the student's output re-noised "
                              "to a small step; one-step: the teacher's own estimate at k = K from the student's "
                              "noise, the mean of its samples")
    distill.add_argument("--prior", choices=PRIORS,
                         help="the student's identity prior in place of the teacher's (the teacher still reads its "
                              "own); with --init from a student of another prior, its prior encoder starts fresh")
    _training_flags(distill)
    distill.set_defaults(run=run_distill)

    predict = sub.add_parser(
        "predict-upper",
        help="store a body model's upper bodies with a dataset, for a hand model to train on",
        description=(
            "Track every clip of the given splits with a body model (offline, without an identity prior) "
            "and store its upper body (head, neck, shoulders, elbows, wrists) beside the clip, in each "
            "shard's predicted_upper.npy. A hand model trained with `--upper-from predicted` then learns "
            "from the upper bodies it meets in the cascade rather than the true ones. Shards that have "
            "them are kept, so a rerun resumes; SPLIT/predicted_upper.json records the body model and its "
            "upper-body MPJPE."
        ),
        epilog=("Example: rewind predict-upper --body tracker/checkpoints/real-motion/body-student.pt "
                "--data data/real-motion --splits train,val"),
    )
    predict.add_argument("--body", required=True, metavar="MODEL.pt", help="the cascade's body model")
    predict.add_argument("--data", required=True, metavar="DIR", help="a dataset from `rewind synth dataset`")
    predict.add_argument("--splits", default="train,val", help="comma-separated splits (default train,val)")
    predict.add_argument("--seed", type=int, default=0, help="diffusion noise seed")
    predict.add_argument("--json", action="store_true", help="print a JSON summary")
    predict.set_defaults(run=run_predict_upper)

    calibrate = sub.add_parser(
        "calibrate-hold",
        help="measure how a body model's output is best held to a person's bone lengths",
        description=(
            "Track every clip of a held-out split with the body model and each clip's identity prior (its "
            "exemplars, or its bone lengths), measure the model's error at each body joint after Procrustes "
            "alignment, and choose how loosely the bones keep the person's lengths: the softness whose held "
            "output has the lowest PA-MPJPE body there. Both are stored in the checkpoint (its weights "
            "unchanged), and `rewind track --hold-bone-lengths` then moves each joint as far as the model is "
            "unsure of it. Calibrate on a validation split, never on a split you report."
        ),
        epilog=("Example: rewind calibrate-hold --model tracker/checkpoints/real-motion/body-student-prior-exemplar.pt "
                "--data data/real-motion --split val"),
    )
    calibrate.add_argument("--model", required=True, metavar="MODEL.pt",
                           help="a body model with an exemplar or bone-length prior (rewritten with its hold)")
    calibrate.add_argument("--data", required=True, metavar="DIR", help="a dataset from `rewind synth dataset`")
    calibrate.add_argument("--split", default="val", help="the held-out split measured on (default val)")
    calibrate.add_argument("--seeds", type=int, default=2, help="sampling seeds per clip (default 2)")
    calibrate.add_argument("--json", action="store_true", help="print the report as JSON")
    calibrate.set_defaults(run=run_calibrate_hold)

    mean = sub.add_parser(
        "mean-pose",
        help="write the baseline that ignores the cameras: a training split's mean pose",
        description=(
            "Average the pose of every frame of a dataset's training split in the device's local frame and "
            "write it with its provenance. `rewind track --model mean-pose` places the shipped one (from the "
            "real-motion benchmark, tracker/checkpoints/real-motion/mean-pose.json) at every frame's device "
            "pose: the figure a tracker must beat to show it uses what the cameras see."
        ),
        epilog=("Example: rewind mean-pose --data data/real-motion "
                "--out tracker/checkpoints/real-motion/mean-pose.json"),
    )
    mean.add_argument("--data", required=True, metavar="DIR", help="a dataset from `rewind synth dataset`")
    mean.add_argument("--out", required=True, metavar="MEAN_POSE.json")
    mean.add_argument("--json", action="store_true", help="print a JSON summary")
    mean.set_defaults(run=run_mean_pose)

    track = sub.add_parser(
        "track",
        help="track a clip: 56 world keypoints per frame",
        description=(
            "Read a clip directory and write the tracked whole-body keypoints as a keypoint sequence "
            "file. The 2D keypoints come from the clip's stereo images through the image front-end "
            "(the egocentric heatmap network), or from its keypoints2d.json. The REWIND models run causally (the same "
            "numbers as streaming the clip frame by frame); --model triangulate is the per-frame stereo "
            "triangulation baseline, --model mean-pose the baseline that ignores the cameras (the mean pose "
            "of the real-motion training split at every frame's device pose): what any model must beat."
        ),
        epilog="Example: rewind track demo/clip --out demo/result.json --profile demo/clip/gt.json --prior exemplar",
    )
    track.add_argument("clip", metavar="CLIP_DIR")
    track.add_argument("--out", required=True, metavar="RESULT.json")
    who = track.add_mutually_exclusive_group()
    who.add_argument("--profile", metavar="PROFILE.json",
                     help="an identity prior file: a profile (rewind.profile/1), a bare prior (rewind.identity/1), "
                          "or a keypoint file holding one (a clip's gt.json)")
    who.add_argument("--profile-id", metavar="ID", help="an enrolled profile of the store (see `rewind profiles list`)")
    track.add_argument("--store", metavar="DIR", help="profile store for --profile-id (default: $REWIND_PROFILE_STORE "
                                                      "or ./profiles)")
    track.add_argument("--prior", choices=PRIORS,
                       help="which prior of the profile conditions the tracker: each has its own shipped body "
                            "model (exemplar: the models trained on real motion capture; height, shape, bones: "
                            "models trained on synthetic motion, for comparison); none tracks without (default: "
                            "exemplar with a profile)")
    track.add_argument("--model", default="student",
                       help="student or teacher (the shipped cascades: body and hand model of the --prior; the "
                            "student's pair (no prior or the exemplars) was distilled towards the teacher's one-step "
                            "estimate, its hand model reading no upper body, and tracking images it is the pair "
                            "fine-tuned on the image front-end's detections), "
                            "onestep (the teacher's body network and the hand network trained without the upper "
                            "body, each sampled in one step: the most accurate on real motion, exemplar prior or "
                            "none; from images its pair fine-tuned on the front-end's detections), perframe, "
                            "triangulate or mean-pose (the baselines), or a run folder / .pt file of a body model "
                            "with --hand-model (default: student)")
    track.add_argument("--hand-model", metavar="MODEL.pt",
                       help="the hand model to cascade after a body model given as a path (the shipped ones "
                            "come in pairs); a body model needs one, or --no-hands")
    track.add_argument("--no-hands", action="store_true",
                       help="track the body only, with no hand model: the finger keypoints stay on the wrists "
                            "(rewind evaluate then reports no hand metrics)")
    track.add_argument("--input", choices=("images", "keypoints"),
                       help="track from the clip's stereo images (the image front-end finds the 2D keypoints) or "
                            "from its keypoints2d.json (default: images when the clip has them)")
    track.add_argument("--hold-bone-lengths", action="store_true",
                       help="with a profile and the exemplar or bones prior: move the output to the most likely "
                            "pose with the person's bone lengths (the mean over the profile's exemplar poses, or its "
                            "bone lengths), each joint as far as the body model is unsure of it, as its "
                            "`rewind calibrate-hold` measured (uncalibrated: every bone to its length); the fingers "
                            "follow their wrists")
    track.add_argument("--seed", type=int, default=0, help="diffusion noise seed")
    track.add_argument("--viz", metavar="OUT.mp4", help="also write a video: both views with the projected skeleton "
                                                        "beside a 3D view of it")
    track.add_argument("--json", action="store_true", help="print a JSON summary")
    track.set_defaults(run=run_track)


def _train_config(args, one_step: bool):
    from tracker.config import TrainConfig

    if not (Path(args.data) / "train").is_dir():
        raise CommandError(f"--data {args.data}: no train split; build one with `rewind synth dataset`")
    return TrainConfig(data=args.data, window=args.window, batch_size=args.batch_size, steps=args.steps,
                       learning_rate=args.lr, lr_decay=args.lr_decay, seed=args.seed, validate_every=args.validate_every,
                       checkpoint_every=args.validate_every, one_step=one_step, budget_hours=args.budget_hours,
                       upper_noise_m=args.upper_noise, upper_from=args.upper_from, **_exemplar_noise(args.exemplar_noise))


def _exemplar_noise(path: str | None) -> dict[str, float]:
    """TrainConfig's exemplar noise fields from a fitted noise model's file."""
    if path is None:
        return {}
    try:
        fitted = json.loads(Path(path).read_text())
        return {"exemplar_noise_m": float(fitted["sigma_m"]), "exemplar_rotation_deg": float(fitted["rotation_deg"]),
                "exemplar_swap": float(fitted["swap"])}
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise CommandError(f"--exemplar-noise {path}: not a noise model from `python -m benchmarks.enrolment_noise` "
                           f"({error!r})") from None


def run_train(args: argparse.Namespace) -> int:
    from tracker.baselines import per_frame_config
    from tracker.config import DenoiserConfig
    from tracker.train import train

    if args.per_frame:
        model = per_frame_config(args.part, prior=args.prior, prior_dropout=args.prior_dropout)
    else:
        size = SIZES[args.size] | ({"dim": args.dim} if args.dim else {})
        if args.no_upper_body and args.part != "hand":
            raise CommandError("--no-upper-body: only a hand model has an upper-body condition (--part hand)")
        model = DenoiserConfig(part=args.part, prior=args.prior, prior_dropout=args.prior_dropout,
                               diffusion=not args.no_diffusion, upper_condition=not args.no_upper_body,
                               frame_identity=args.frame_identity,
                               exemplar_attention=args.exemplar_attention, **size)
    checkpoint = train(args.out, model, _train_config(args, args.one_step), init_path=args.init)
    print(f"wrote {checkpoint}")
    return 0


def run_distill(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tracker.checkpoint import load_checkpoint
    from tracker.train import train

    teacher, _ = load_checkpoint(args.teacher)
    model = replace(teacher.config, **SIZES[args.size] | ({"dim": args.dim} if args.dim else {}),
                    frame_identity=args.frame_identity, exemplar_attention=args.exemplar_attention,
                    prior=args.prior or teacher.config.prior)
    config = replace(_train_config(args, one_step=True), distill_target=args.distill_target)
    checkpoint = train(args.out, model, config, teacher_path=args.teacher,
                       init_path=args.init)
    print(f"wrote {checkpoint}")
    return 0


def run_predict_upper(args: argparse.Namespace) -> int:
    from tracker.predicted_upper import predict_split_upper

    body = _model_file(args.body, "--body")
    records = {}
    for split in [s for s in args.splits.split(",") if s]:
        try:
            records[split] = predict_split_upper(args.data, split, body, args.seed, progress=not args.json)
        except (FileNotFoundError, ValueError) as e:
            raise CommandError(str(e)) from None
        if not args.json:
            print(f"{split}: upper bodies of {body} stored; their MPJPE {records[split]['upper_body_mpjpe_mm']} mm")
    if args.json:
        print_json({"data": args.data, "splits": records})
    return 0


def run_calibrate_hold(args: argparse.Namespace) -> int:
    from body.checkpoint_file import is_compressed, load_payload, save_payload
    from body.provenance import code_version
    from tracker.checkpoint import FORMAT, command_line, load_checkpoint
    from tracker.hold_calibration import calibrate

    path = Path(args.model)
    if not path.is_file():
        raise CommandError(f"--model {args.model}: no such checkpoint")
    if args.seeds < 1:
        raise CommandError(f"--seeds must be at least 1, not {args.seeds}")
    if not (Path(args.data) / args.split / "identities.json").is_file():
        raise CommandError(f"--data {args.data}: no {args.split} split (build it with `rewind synth dataset`)")
    try:
        body, info = load_checkpoint(path)
        if body.config.part != "body":
            raise ValueError(f"a bone hold calibrates a body model, not a {body.config.part} model")
        hold, report = calibrate(body, info.get("sample_steps", 10), args.data, args.split, args.seeds)
    except ValueError as e:
        raise CommandError(f"--model {args.model}: {e}") from None
    payload = load_payload(path, FORMAT, "REWIND")
    payload["bone_hold"] = {**hold.to_dict(), "calibration": {
        **report, "data": args.data, "command": command_line(), "code_version": code_version()}}
    save_payload(path, payload, xz=is_compressed(path))
    if args.json:
        print_json({"model": args.model, **payload["bone_hold"]})
        return 0
    print(f"{args.model}: calibrated on {report['clips']} {args.split} clips x {args.seeds} seeds")
    print("  joint error (mm): " + ", ".join(f"{k} {v:.0f}" for k, v in report["joint_error_mm"].items()))
    for label, value in report["pa_mpjpe_body_mm"].items():
        print(f"  PA-MPJPE body {label}: {value:.2f} mm")
    print(f"  chosen softness: {hold.softness_m * 1000:g} mm (stored in the checkpoint)")
    return 0


def run_mean_pose(args: argparse.Namespace) -> int:
    from body.provenance import code_version
    from synth.dataset import split_summaries
    from tracker.checkpoint import command_line
    from tracker.evaluation import training_mean_pose
    from tracker.mean_pose_file import save_mean_pose

    data = Path(args.data)
    if not (data / "rig.json").is_file():
        raise CommandError(f"--data {args.data}: not a dataset (no rig.json; make one with `rewind synth dataset`)")
    try:
        pose = training_mean_pose(data)
    except (FileNotFoundError, ValueError) as e:
        raise CommandError(str(e)) from None
    save_mean_pose(args.out, pose, command=command_line(), data=args.data, data_summary=split_summaries(data),
                   code_version=code_version())
    height = float(pose[:, 2].max() - pose[:, 2].min())  # local frames are Z up
    if args.json:
        print_json({"out": args.out, "data": args.data, "height_m": round(height, 4)})
    else:
        print(f"wrote {args.out}: the mean pose of {args.data}'s training split ({height:.2f} m from top to bottom)")
    return 0


def _model_file(path: str, flag: str = "--model") -> Path:
    from tracker.pipeline import MODELS

    p = Path(path)
    p = p / "model.pt" if p.is_dir() else p
    if not p.is_file():
        raise CommandError(f"{flag} {path}: no model.pt there (train one with `rewind train`, or name a shipped "
                           f"model: {', '.join(MODELS)}){_shipped_hint(path)}")
    return p


def _shipped_hint(name: str) -> str:
    """How to ask for a shipped checkpoint named without its path, e.g. `body-student`: the
    flags of the first shipped model whose body network it is (the models that sample their
    files in other steps than the files record, like onestep, last)."""
    from itertools import product

    from tracker.pipeline import MODEL_STEPS, MODELS, SHIPPED, SYNTHETIC, ModelError, shipped_checkpoints

    stem = Path(name).name.removesuffix(".pt")
    directory = next((d for d in (SHIPPED, SYNTHETIC) if (d / f"{stem}.pt").is_file()), None)
    if directory is None:
        return ""
    if stem.startswith("hand-"):
        return f"; {stem} is a hand model: --hand-model {directory / stem}.pt after a body --model"
    models = sorted(MODELS, key=lambda m: m in MODEL_STEPS)
    for model, inputs, prior in product(models, ("keypoints", "images"), (None, "height", "shape", "bones")):
        try:
            paths = shipped_checkpoints(model, prior, inputs)
        except ModelError:
            continue
        if paths is not None and paths[0] == directory / f"{stem}.pt":
            flags = f"--model {model}" + (" --input images" if inputs == "images" else "") + (
                f" --prior {prior}" if prior else "")
            return f"; {stem} is what {flags} runs"
    return f"; give the shipped checkpoint by its path: {directory / stem}.pt"


def _load_profile(path: str):
    """The identity prior of a profile file, a bare prior, or a keypoint file holding one."""
    import json

    from body.identity import IdentityError, IdentityPrior
    from body.keypoint_file import KeypointFileError, parse_keypoints
    from enroll.store import PROFILE_FORMAT

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CommandError(f"--profile {path}: not a readable JSON file ({e})") from None
    if isinstance(data, dict) and data.get("format") == PROFILE_FORMAT:
        data = data.get("identity")
    try:
        return IdentityPrior.from_dict(data)
    except IdentityError as first:
        try:
            sequence = parse_keypoints(data, path)
        except KeypointFileError:
            raise CommandError(f"--profile {path}: {first}") from None
        if sequence.identity is None:
            raise CommandError(f"--profile {path}: a keypoint file without an identity") from None
        return sequence.identity


def _identity(args: argparse.Namespace):
    """The identity prior of --profile-id or --profile, or None; a prior asked for needs one."""
    if args.profile_id:
        from enroll.store import ProfileStore, StoreError

        try:
            prior = ProfileStore(args.store).get(args.profile_id).identity
        except StoreError as e:
            raise CommandError(f"--profile-id: {e}") from None
    else:
        prior = _load_profile(args.profile) if args.profile else None
    if args.prior not in (None, "none") and prior is None:
        raise CommandError(f"--prior {args.prior}: there is no profile to condition on; give --profile or "
                           "--profile-id (or --prior none)")
    return prior


def _cascade(args: argparse.Namespace, prior, inputs: str):
    """The models of --model tracking from `inputs` (or the baseline it names), checked
    against the other flags."""
    from tracker.pipeline import BASELINES, MODELS, Baseline, ModelError, load_cascade, shipped_cascade

    try:
        if args.model in MODELS:
            if args.hand_model:
                raise CommandError(f"--hand-model: --model {args.model} comes with its own; give the body model as a "
                                   "path to cascade another hand model after it")
            cascade = shipped_cascade(args.model, None if args.model in BASELINES else args.prior, inputs)
        else:
            hand = args.hand_model and _model_file(args.hand_model, "--hand-model")
            cascade = load_cascade(_model_file(args.model), hand)
            if args.prior not in (None, "none", cascade.prior):
                raise CommandError(f"--prior {args.prior}: the model was trained with the {cascade.prior} prior")
    except ModelError as e:
        raise CommandError(str(e)) from None
    if isinstance(cascade, Baseline) and prior is not None and args.prior != "none":
        raise CommandError(f"--model {args.model} takes no identity prior (leave out --profile / --profile-id "
                           "and --prior)")
    return _hands(cascade, args)


def _hands(cascade, args: argparse.Namespace):
    """The cascade with its hand model checked: a body model alone would leave every finger
    keypoint on its wrist, so that needs --no-hands, which drops a hand model."""
    from dataclasses import replace

    from tracker.pipeline import Baseline

    if isinstance(cascade, Baseline) or cascade.body.config.part != "body":
        if args.no_hands or args.hand_model:
            flag = "--no-hands" if args.no_hands else "--hand-model"
            how = "has no network" if isinstance(cascade, Baseline) else "tracks the whole body in one model"
            raise CommandError(f"{flag}: --model {args.model} {how}; it takes no hand model")
        return cascade
    if args.no_hands:
        if args.hand_model:
            raise CommandError("--no-hands and --hand-model: give one of them")
        return replace(cascade, hand=None)
    if cascade.hand is None:
        raise CommandError(f"--model {args.model} is a body model: give its hand model with --hand-model "
                           "(e.g. tracker/checkpoints/real-motion/hand-student.pt), or --no-hands to track the "
                           "body only")
    if cascade.hand.config.part != "hand":
        raise CommandError(f"--hand-model {args.hand_model}: a {cascade.hand.config.part} model, not a hand model")
    return cascade


def run_track(args: argparse.Namespace) -> int:
    import torch

    from body.keypoint_file import KeypointSequence, save_keypoints
    from body.clip import load_clip
    from tracker.bone_lengths import PRIORS_WITH_LENGTHS
    from tracker.pipeline import InputError, ModelError, clip_detections, clip_inputs, track_clip

    clip = load_clip(args.clip)
    prior = _identity(args)
    try:
        inputs = clip_inputs(clip, args.input)
    except InputError as e:
        raise CommandError(str(e)) from None
    cascade = _cascade(args, prior, inputs)  # every flag is checked before the images are read
    if args.hold_bone_lengths and (prior is None or getattr(cascade, "prior", "none") not in PRIORS_WITH_LENGTHS):
        raise CommandError("--hold-bone-lengths takes the lengths from a profile: give --profile or --profile-id, "
                           f"with --prior {' or '.join(PRIORS_WITH_LENGTHS)}")
    torch.set_num_threads(2)  # the image network's convolutions use both cores
    start = time.perf_counter()
    try:
        detections, inputs = clip_detections(clip, inputs)
    except InputError as e:
        raise CommandError(str(e)) from None
    detect_seconds = time.perf_counter() - start
    # a frame is many small operations: one thread beats a pool that spins between them
    torch.set_num_threads(1)
    start = time.perf_counter()
    try:
        keypoints = track_clip(cascade, clip.rig, detections, clip.camera_poses, prior,
                               use_prior=args.prior != "none", seed=args.seed,
                               hold_bone_lengths=args.hold_bone_lengths)
    except ModelError as e:
        raise CommandError(str(e)) from None
    seconds = time.perf_counter() - start
    save_keypoints(args.out, KeypointSequence(keypoints, clip.timestamps, clip.fps))
    if args.viz:
        from tracker.visualize import write_video

        write_video(args.viz, clip, keypoints, detections)
    summary = {"out": args.out, "viz": args.viz, "frames": len(clip), "model": args.model, "input": inputs,
               "detect_seconds": round(detect_seconds, 3), "seconds": round(seconds, 3),
               "ms_per_frame": round(1000 * seconds / len(clip), 3),
               "detect_ms_per_frame": round(1000 * detect_seconds / len(clip), 3)}
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {args.out}: {len(clip)} frames from {inputs}, {summary['detect_ms_per_frame']:.2f} ms per frame "
              f"for the 2D keypoints and {summary['ms_per_frame']:.2f} ms per frame for the cascade")
    return 0
