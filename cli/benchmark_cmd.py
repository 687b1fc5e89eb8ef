"""`rewind benchmark`: the paper's tables and the speed measurements on this machine."""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from cli.common import CommandError

COLUMNS = ("mpjpe_body", "pa_mpjpe_body", "mpjpe_hand", "pa_mpjpe_hand", "bone_err", "foot_skate", "foot_height_err")
HEADERS = ("MPJPE body", "PA-MPJPE body", "MPJPE hand", "PA-MPJPE hand", "Bone Err.", "Foot Skate", "Foot Height Err.")
CHECKPOINTS = Path(__file__).resolve().parents[1] / "tracker" / "checkpoints"  # the synthetic benchmark's


def _shown(path: str) -> str:
    """A path as the command line should repeat it: relative when it lies below here."""
    import os

    relative = os.path.relpath(path)
    return path if relative.startswith("..") else relative


EXEMPLAR_NOISE_M = 0.02  # stand-in for the error of exemplars estimated from photos


def add_parser(sub) -> None:
    p = sub.add_parser("benchmark", help="reproduce the paper's tables and measure speed",
                       description="Benchmarks on the synthetic test split; results as JSON and Markdown.")
    which = p.add_subparsers(dest="benchmark", metavar="WHICH", required=True)
    tables = {
        "table1": ("Table 1a: baselines, REWIND and the identity priors (mean over seeds)",
                   "Every row of the paper's Table 1a that the checkpoints allow: per-frame baselines, REWIND's "
                   "student (the pair `rewind track --model student` runs, where the folder has it) and "
                   "10-step teacher without a prior, + Height / + Shape / + Bone lengths (their own "
                   "checkpoints), + Exemplar (the exemplars enrolment made from photos of each clip's "
                   "exemplar poses, when the split has them from `python -m benchmarks.enrolled_exemplars`; "
                   "else ground-truth exemplars with "
                   f"{100 * EXEMPLAR_NOISE_M:.0f} cm noise standing in) and + Exemplar-dagger (ground-truth "
                   "exemplars), then the one-step cascade (`rewind track --model onestep`) without a prior "
                   "and with the exemplars. Rows without a checkpoint are listed as missing.", "test"),
        "priors": ("Table 1a's identity priors in the No Diffusion family (regression models)",
                   "No Diffusion (the teacher's network trained as plain regression) without a prior, + Height / "
                   "+ Shape / + Bone lengths (body-nodiffusion-height, -shape, -bones: each trained as "
                   "body-nodiffusion is, with its prior in place of the exemplars), + Exemplar (enrolled, as in "
                   "table1) and + Exemplar-dagger: the priors compared where a model per prior is affordable.",
                   "test"),
        "student-priors": ("Table 1a's identity priors in the student's family (fine-tunes of the student)",
                           "The shipped body student fine-tuned once per prior, the same steps each "
                           f"({STUDENT_PRIORS}-height, -shape, -bones: its prior encoder fresh, the rest from the "
                           "student, distilled from the exemplar teacher), and once keeping its exemplars (the "
                           f"control, {STUDENT_PRIORS}-exemplar): the control without a prior, + Height / + Shape / "
                           "+ Bone lengths, then the control's + Exemplar (enrolled, as in table1) and "
                           "+ Exemplar-dagger; then the exemplar rows of the control's steps trained on exemplars "
                           f"corrupted as enrolment's are ({ENROLMENT_NOISE}, `rewind distill --exemplar-noise`), "
                           "and the no-prior and exemplar rows of the control's steps with exemplar attention "
                           f"besides AdaIN ({EXEMPLAR_ATTENTION}, `rewind distill --exemplar-attention`); "
                           "last, + Bone lengths and the exemplar rows with the output held to the bone lengths "
                           "their prior gives (`tracker.bone_lengths`).",
                           "test"),
        "ablation": ("Table 2: no diffusion, joint body-hand, one step without distillation, REWIND, multi-step",
                     "The paper's Table 2 rows, none of them using a prior: plain regression, one model for all "
                     "56 keypoints, a one-step model trained without a teacher, the distilled student and its "
                     "10-step teacher; beside them, the hand model trained without the upper body (Sep. "
                     "Body-Hand: 10 steps, distilled, sampled in one step, distilled towards its one-step "
                     "estimate, that annealed, and a student of the teacher's size distilled towards it), the "
                     "students distilled towards their teachers' one-step estimates (`rewind distill "
                     "--distill-target one-step`), the teacher sampled in one step, and the "
                     "one-step cascade (`rewind track --model onestep`).", "test"),
        "exemplars": ("the supplement's exemplar count: 5, 10 and 25 ground-truth exemplars",
                      "The distilled student with 5, 10 and 25 exemplars drawn from each clip's exemplar pool "
                      "(poses of reserved clips of the identity: the dataset needs exemplar pools), beside no "
                      "prior, and with 10 poses of the tracked clip itself: a reference for the most an exemplar "
                      "set could tell this model. Then the same for the student whose frame encoder also reads "
                      "the identity (body-student-frame-identity) and for its control, fine-tuned the same "
                      "steps without that path (body-student-finetuned) and for the control's steps distilled "
                      "towards the teacher's one-step estimate (body-student-onestep-distilled), where the "
                      "checkpoints have them.",
                      "test"),
        "length": ("length generalisation: 1960-frame sequences against 196-frame pieces of them",
                   "The REWIND student (as table1's) on the test_long split: each 1960-frame sequence "
                   "tracked whole, and the same sequence tracked as ten independent 196-frame pieces; the "
                   "model never sees absolute time, so the errors should match.", None),
    }
    for name, (help_text, description, split) in tables.items():
        table = which.add_parser(name, help=help_text, description=description)
        table.add_argument("--data", default="data/synthetic", metavar="DIR")
        table.add_argument("--checkpoints", default=str(CHECKPOINTS), metavar="DIR")
        table.add_argument("--seed-checkpoints", metavar="DIR",
                           help="the same models trained with another training seed (same file names): each row "
                                "is then the mean over both, ± half their range")
        if split:
            table.add_argument("--split", default=split)
        table.add_argument("--seeds", type=int, default=5)
        table.add_argument("--max-clips", type=int, metavar="N", help="only the first N clips (quick looks)")
        table.add_argument("--only", metavar="TEXT", action="append",
                           help="only the rows whose label contains TEXT, beside the mean pose (e.g. 'held'); "
                                "repeat it for the rows with any of several")
        table.add_argument("--out", default=f"benchmarks/results/{name}", metavar="PREFIX",
                           help="writes PREFIX.json and PREFIX.md")
        table.set_defaults(run=run_table, table=name)

    speed = which.add_parser(
        "speed", help="per-frame streaming latency and offline throughput on this machine",
        description=("The cascade's streaming latency per frame (student, onestep and teacher) and, end to end, a "
                     "stereo clip streamed frame by frame from its videos: decoding both frames, preparing them, the "
                     "heatmap network on both views, reading keypoints off the heatmaps, and the student "
                     "cascade, each stage's milliseconds; where the clip's gt.json names its person, also the "
                     "cascade tracking them (cascade_profile) and held to their bone lengths (cascade_held), "
                     "with the frame rates those give end to end."))
    speed.add_argument("--checkpoints", metavar="DIR",
                       help="the folder of the cascades to time (default: the shipped ones `rewind track` runs, "
                            "tracker/checkpoints/real-motion)")
    speed.add_argument("--frames", type=int, default=300)
    speed.add_argument("--clip", default="samples/clip", metavar="CLIP_DIR", help="stereo clip for the end-to-end run")
    speed.add_argument("--out", default="benchmarks/results/speed.json", metavar="FILE")
    speed.set_defaults(run=run_speed)


def _load(directory: Path, name: str):
    from tracker.checkpoint import load_checkpoint

    path = directory / f"{name}.pt"
    return load_checkpoint(path) if path.is_file() else (None, None)


def _cascade(directory: Path, body_name: str, hand_name: str | None, hand_required: bool = False,
             steps: int | None = None, **kw):
    """A Method of the body checkpoint `body_name` cascaded with `hand_name`, each sampled in
    the steps its file records or in `steps`; the body alone when that hand model is missing
    (its row's hand metrics are then n/a), unless the row is about the hand model
    (`hand_required`); None when a needed checkpoint is missing."""
    from tracker.evaluation import Method

    body, info = _load(directory, body_name)
    hand, hinfo = _load(directory, hand_name) if hand_name else (None, None)
    if body is None or (hand_required and hand is None):
        return None
    return Method(body_name, body, hand, steps or info.get("sample_steps", 10),
                  steps or (hinfo or {}).get("sample_steps", 10), **kw)


def _student_names(directory: Path) -> tuple[str, str]:
    """The body and hand checkpoint names of `directory`'s student cascade: the pair
    `--model student` runs (tracker.pipeline.STUDENT_MODELS) where the folder has its body
    model, else the SDS-distilled `body-student` and `hand-student` (as the synthetic-motion
    folder ships)."""
    from tracker.pipeline import STUDENT_MODELS

    return STUDENT_MODELS if (directory / f"{STUDENT_MODELS[0]}.pt").is_file() else ("body-student", "hand-student")


def _one_step(directory: Path, **kw):
    """The shipped `onestep` cascade (tracker.pipeline.ONE_STEP_MODELS, one step each)."""
    from tracker.pipeline import MODEL_STEPS, ONE_STEP_MODELS

    return _cascade(directory, *ONE_STEP_MODELS, steps=MODEL_STEPS["onestep"], **kw)


def _mean_pose_method(data: Path):
    """The baseline that ignores the images, which `run_table` puts first in every table."""
    from tracker.evaluation import Method, training_mean_pose

    return Method("mean pose", deterministic=True, mean_pose=training_mean_pose(data))


def _prior_rows(directory: Path, body: str, hand: str, enrolled: bool, exemplar_body: str | None = None, **kw):
    """The identity-prior rows of one model family: + Height / + Shape / + Bone lengths (the
    checkpoints `body`-height, -shape, -bones), then the exemplar rows of `exemplar_body`
    (default `body` itself)."""
    rows = [(label, _cascade(directory, f"{body}-{prior}", hand, use_prior=True, **kw))
            for prior, label in (("height", "+ Height"), ("shape", "+ Shape"), ("bones", "+ Bone lengths"))]
    return rows + _exemplar_prior_rows(directory, exemplar_body or body, hand, enrolled, **kw)


def _exemplar_prior_rows(directory: Path, body: str, hand: str, enrolled: bool, **kw):
    """+ Exemplar / + Exemplar-dagger (`body` itself, when its prior is the exemplars).
    `enrolled`: the + Exemplar row from the split's enrolled exemplars, else from noisy true
    ones."""
    model, _ = _load(directory, body)
    exemplar = model is not None and model.config.prior == "exemplar"
    if enrolled:
        rows = [("+ Exemplar (enrolled from photos)",
                 _cascade(directory, body, hand, use_prior=True, exemplars="enrolled", **kw) if exemplar else None)]
    else:
        rows = [(f"+ Exemplar (ground truth + {100 * EXEMPLAR_NOISE_M:.0f} cm noise)",
                 _cascade(directory, body, hand, use_prior=True, exemplar_noise_m=EXEMPLAR_NOISE_M, **kw)
                 if exemplar else None)]
    rows.append(("+ Exemplar-dagger (ground truth)",
                 _cascade(directory, body, hand, use_prior=True, **kw) if exemplar else None))
    return rows


ONE_STEP_LABEL = "REWIND one-step (teacher networks at k = K, Sep. Body-Hand hands)"
# the students distilled towards their teacher's one-step estimate (`--distill-target one-step`)
ONE_STEP_TARGET = "distilled towards the teacher's one-step estimate"


def _table1_rows(directory: Path, enrolled: bool = False):
    """(label, Method or None when its checkpoints are missing)."""
    from tracker.evaluation import Method
    from tracker.pipeline import MODEL_STEPS, ONE_STEP_MODELS

    student = _student_names(directory)
    return [("Triangulation (per-frame)", Method("triangulate", deterministic=True)),
            ("Per-frame regression", _cascade(directory, "perframe-joint", None, deterministic=True)),
            ("REWIND (one-step student)", _cascade(directory, *student)),
            ("REWIND teacher (10 steps)", _cascade(directory, "body-teacher", "hand-teacher")),
            *_prior_rows(directory, *student, enrolled),
            (ONE_STEP_LABEL, _one_step(directory)),
            *((f"{ONE_STEP_LABEL} {label}", method) for label, method in
              _exemplar_prior_rows(directory, *ONE_STEP_MODELS, enrolled, steps=MODEL_STEPS["onestep"]))]


def _regression_prior_rows(directory: Path, enrolled: bool = False):
    """Table 1a's prior rows in the No Diffusion family, whose models cost a quarter of a
    diffusion teacher and student: each prior's model trained as body-nodiffusion is."""
    return [("No Diffusion, no prior", _cascade(directory, "body-nodiffusion", "hand-nodiffusion", deterministic=True)),
            *_prior_rows(directory, "body-nodiffusion", "hand-nodiffusion", enrolled, deterministic=True)]


STUDENT_PRIORS = "body-student-prior"  # + -exemplar (the control), -height, -shape, -bones
# the control's steps with its training exemplars corrupted as enrolment's are (`rewind
# distill --exemplar-noise`)
ENROLMENT_NOISE = f"{STUDENT_PRIORS}-exemplar-enrolment-noise"
# the control's steps with exemplar attention besides AdaIN (`rewind distill --exemplar-attention`)
EXEMPLAR_ATTENTION = f"{STUDENT_PRIORS}-exemplar-attention"


def _student_prior_rows(directory: Path, enrolled: bool = False):
    """Table 1a's prior rows in the student's family: the shipped body student fine-tuned
    the same steps once per prior (`STUDENT_PRIORS`-height, -shape, -bones, each with its
    prior in place of the exemplars), and, keeping the exemplars, the control whose rows
    are the no-prior and exemplar ones; each with the shipped hand student."""
    hand = _student_names(directory)[1]
    control = f"{STUDENT_PRIORS}-exemplar"
    return [("REWIND student fine-tuned with its exemplars (the control), no prior", _cascade(directory, control, hand)),
            *_prior_rows(directory, STUDENT_PRIORS, hand, enrolled, exemplar_body=control),
            *[(f"{label}, trained on enrolment-like exemplars", method)
              for label, method in _exemplar_prior_rows(directory, ENROLMENT_NOISE, hand, enrolled)],
            ("REWIND student fine-tuned as the control with exemplar attention, no prior",
             _cascade(directory, EXEMPLAR_ATTENTION, hand)),
            *[(f"{label}, with exemplar attention", method)
              for label, method in _exemplar_prior_rows(directory, EXEMPLAR_ATTENTION, hand, enrolled)],
            # the priors that give bone lengths, the output held to them (tracker.bone_lengths)
            ("+ Bone lengths, held to them", _cascade(directory, f"{STUDENT_PRIORS}-bones", hand, use_prior=True,
                                                      hold_bone_lengths=True)),
            *[(f"{label}, held to their bone lengths", method)
              for label, method in _exemplar_prior_rows(directory, control, hand, enrolled, hold_bone_lengths=True)],
            *[(f"{label}, trained on enrolment-like exemplars, held to their bone lengths", method)
              for label, method in _exemplar_prior_rows(directory, ENROLMENT_NOISE, hand, enrolled,
                                                        hold_bone_lengths=True)]]


def _ablation_rows(directory: Path):
    from tracker.pipeline import STUDENT_MODELS

    return [("No Diffusion (regression)", _cascade(directory, "body-nodiffusion", "hand-nodiffusion", deterministic=True)),
            ("Joint Body-Hand (one model, distilled)", _cascade(directory, "joint-student", None)),
            ("Sep. Body-Hand (hands without the upper body, 10-step teacher)",
             _cascade(directory, "body-student", "hand-separate", hand_required=True)),
            ("Sep. Body-Hand (hands without the upper body, distilled one-step student)",
             _cascade(directory, "body-student", "hand-student-separate", hand_required=True)),
            ("Sep. Body-Hand (hands without the upper body, 10-step teacher sampled in one step)",
             _cascade(directory, "body-student", "hand-separate", hand_required=True, steps=1)),
            (f"Sep. Body-Hand (hands without the upper body, {ONE_STEP_TARGET})",
             _cascade(directory, "body-student", "hand-student-separate-onestep-distilled", hand_required=True)),
            (f"Sep. Body-Hand (hands without the upper body, {ONE_STEP_TARGET}, then annealed)",
             _cascade(directory, "body-student", "hand-student-separate-annealed", hand_required=True)),
            (f"Sep. Body-Hand (hands without the upper body, the teacher's size, {ONE_STEP_TARGET})",
             _cascade(directory, "body-student", "hand-student-separate-teacher-size", hand_required=True)),
            (f"REWIND with both students {ONE_STEP_TARGET} (Sep. Body-Hand hands)",
             _cascade(directory, *STUDENT_MODELS)),
            ("No Diffusion Distill. (one step, no teacher)", _cascade(directory, "body-onestep", "hand-onestep")),
            ("REWIND (distilled one-step student)", _cascade(directory, "body-student", "hand-student")),
            ("REWIND, hand student trained on noisy upper bodies",
             _cascade(directory, "body-student", "hand-student-noisy-upper", hand_required=True)),
            ("REWIND, hand student trained on the true upper body (the paper)",
             _cascade(directory, "body-student", "hand-student-true-upper", hand_required=True)),
            ("Multi-Step (10-step teacher)", _cascade(directory, "body-teacher", "hand-teacher")),
            ("One step of the 10-step teacher (k = K, no distillation)",
             _cascade(directory, "body-teacher", "hand-teacher", steps=1)),
            (ONE_STEP_LABEL, _one_step(directory))]


EXEMPLAR_COUNTS = (5, 10, 25)


TRACKED_CLIP_LABEL = "+ 10 poses of the tracked clip itself (a reference: no user has them)"
# fine-tunes of the student compared in the exemplar table where they are shipped: the
# identity also in the frame encoder, its control (the same steps without that path), and
# the control's steps distilled towards the teacher's one-step estimate
STUDENT_VARIANTS = (("body-student-frame-identity", "REWIND student, identity also in the frame encoder"),
                    ("body-student-finetuned", "REWIND student fine-tuned as that one, without the path (control)"),
                    ("body-student-onestep-distilled", f"REWIND student fine-tuned as the control, {ONE_STEP_TARGET}"))


def _exemplar_rows(directory: Path, variants: list[tuple[str, str]]):
    """The student with 5 / 10 / 25 exemplars and with poses of the tracked clip itself;
    then each of `variants` without a prior, with 10 and with the tracked clip's (rows of a
    variant missing from `directory` come out None, so that two seeds' tables align)."""
    student = _cascade(directory, "body-student", "hand-student")
    exemplar = student is not None and student.body.config.prior == "exemplar"
    rows = [("REWIND student, no prior", student)]
    for count in EXEMPLAR_COUNTS:
        rows.append((f"+ Exemplar-dagger, {count} exemplars",
                     _cascade(directory, "body-student", "hand-student", use_prior=True, exemplar_count=count)
                     if exemplar else None))
    rows.append((TRACKED_CLIP_LABEL, _cascade(directory, "body-student", "hand-student", use_prior=True,
                                              exemplars="tracked-clip") if exemplar else None))
    for name, label in variants:
        rows += [(f"{label}, no prior", _cascade(directory, name, "hand-student")),
                 ("+ Exemplar-dagger, 10 exemplars", _cascade(directory, name, "hand-student", use_prior=True)),
                 (TRACKED_CLIP_LABEL, _cascade(directory, name, "hand-student", use_prior=True,
                                               exemplars="tracked-clip"))]
    return rows


LENGTH_PIECE = 196


def _length_rows(directory: Path):
    """The student on the 1960-frame sequences tracked whole, and on the same sequences
    tracked as ten independent 196-frame pieces (same motions: only the length differs)."""
    return [(f"REWIND student, {how}", _cascade(directory, *_student_names(directory)), "test_long", piece)
            for how, piece in ((f"{LENGTH_PIECE}-frame pieces", LENGTH_PIECE), ("1960 frames whole", None))]


TITLES = {"table1": "Table 1a", "priors": "Table 1a's priors in the No Diffusion family",
          "student-priors": "Table 1a's priors in the student's family",
          "ablation": "Table 2: ablations", "exemplars": "Exemplar count",
          "length": "Length generalisation (196 vs 1960 frames)"}


def run_table(args: argparse.Namespace) -> int:
    from tracker.evaluation import evaluate

    def table_rows(directory: Path):
        if args.table == "length":
            return _length_rows(directory)
        enrolled = (Path(args.data) / args.split / "enrolled").is_dir()
        table = {"table1": lambda: _table1_rows(directory, enrolled),
                 "priors": lambda: _regression_prior_rows(directory, enrolled),
                 "student-priors": lambda: _student_prior_rows(directory, enrolled),
                 "ablation": lambda: _ablation_rows(directory),
                 "exemplars": lambda: _exemplar_rows(directory, variants)}
        return [(label, method, args.split, None) for label, method in table[args.table]()]

    # the student's variants in the exemplar table: those the main checkpoints ship
    variants = [(name, label) for name, label in STUDENT_VARIANTS if (Path(args.checkpoints) / f"{name}.pt").is_file()]
    split = "test_long" if args.table == "length" else args.split
    rows = [("Mean pose (ignores the images)", _mean_pose_method(Path(args.data)), split, None),
            *table_rows(Path(args.checkpoints))]
    # the other training seed's method of each row (None: no such checkpoint there; the
    # mean pose has no training seed)
    others = ([None, *(method for _, method, _, _ in table_rows(Path(args.seed_checkpoints)))]
              if args.seed_checkpoints else [None] * len(rows))
    if args.only:
        kept = [k for k, row in enumerate(rows) if k == 0 or any(text in row[0] for text in args.only)]
        if len(kept) == 1:
            raise CommandError(f"--only {' / '.join(args.only)}: no row of the {args.table} table has it in its label")
        rows, others = [rows[k] for k in kept], [others[k] for k in kept]
    if not (Path(args.data) / split).is_dir():
        raise CommandError(f"--data {args.data}: no {split} split; build it with `rewind synth dataset`")
    if args.table == "exemplars" and not (Path(args.data) / args.split / "exemplar_pool.npy").is_file():
        raise CommandError(f"--data {args.data}: the {args.split} split has no exemplar pools to draw 5 or 25 "
                           f"exemplars from (build a dataset whose config sets exemplar_clips)")
    results = []
    for (label, method, row_split, piece), other in zip(rows, others):
        if method is None:
            results.append({"method": label, "missing": "no checkpoint"})
            print(f"{label:50s} (no checkpoint)")
            continue
        if method.body is not None and method.body.config.part == "body" and method.hand is None:
            label += " (body only: no hand model)"
        metrics = evaluate(method, args.data, row_split, args.seeds, args.max_clips, piece)
        row = {"method": label, **{k: round(v, 2) for k, v in metrics.items()}, "training_seeds": 1}
        if other is not None and method.body is not None:  # a baseline without models has no training seed
            again = evaluate(other, args.data, row_split, args.seeds, args.max_clips, piece)
            row.update({k: round((metrics[k] + again[k]) / 2, 2) for k in COLUMNS if k in metrics and k in again})
            row.update({f"{k}_half_range": round(abs(metrics[k] - again[k]) / 2, 2)
                        for k in COLUMNS if k in metrics and k in again})
            row["training_seeds"] = 2
        results.append(row)
        print(f"{label:50s} " + "  ".join(f"{row[c]:8.1f}" for c in COLUMNS if c in row))
    command = (f"rewind benchmark {args.table} --data {args.data} --checkpoints {_shown(args.checkpoints)}"
               + (f" --seed-checkpoints {_shown(args.seed_checkpoints)}" if args.seed_checkpoints else "")
               + (f" --split {args.split}" if args.table != "length" else "") + f" --seeds {args.seeds}"
               + (f" --max-clips {args.max_clips}" if args.max_clips else "")
               + "".join(f" --only '{text}'" for text in args.only or [])
               + (f" --out {args.out}" if args.out != f"benchmarks/results/{args.table}" else ""))
    _write(args.out, f"{TITLES[args.table]} ({split} split of {args.data}, mm)", command, results)
    return 0


def _write(prefix: str, title: str, command: str, rows: list[dict]) -> None:
    from body.provenance import code_version

    Path(prefix).parent.mkdir(parents=True, exist_ok=True)
    report = {"title": title, "command": command, "code_version": code_version(), "rows": rows}
    Path(f"{prefix}.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [f"# {title}", "", f"`{command}`", "", "| Method | " + " | ".join(HEADERS) + " |",
             "|---|" + "---|" * len(HEADERS)]
    for row in rows:
        cells = (["(no checkpoint)"] * len(COLUMNS) if "missing" in row else
                 [f"{row[c]:.1f} ± {row[c + '_half_range']:.1f}" if c + "_half_range" in row else
                  f"{row[c]:.1f}" if c in row else "n/a" for c in COLUMNS])
        lines.append(f"| {row['method']} | " + " | ".join(cells) + " |")
    Path(f"{prefix}.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {prefix}.json and {prefix}.md")


def synthetic_stream(frames: int):
    """(T, 2, 56, 3) random detections and (T, 2, 4, 4) camera poses of a still device:
    what latency is measured on (it does not depend on the values)."""
    import torch

    g = torch.Generator().manual_seed(0)
    detections = torch.rand(frames, 2, 56, 3, generator=g) * torch.tensor([256.0, 256.0, 1.0])
    poses = torch.eye(4).repeat(frames, 2, 1, 1)
    poses[:, :, 2, 3] = 1.7
    poses[:, 1, 0, 3] = 0.11
    return detections, poses


def streaming_latencies_ms(tracker, detections, poses, prior=None) -> list[float]:
    """Sorted milliseconds of each `tracker.step` over the stream, after a 20-frame warm-up,
    tracking the person of `prior` (an IdentityPrior, or nobody in particular)."""
    tracker.reset(prior)
    tracker.run(detections[:20], poses[:20])
    tracker.reset(prior)
    latencies = []
    for d, p in zip(detections, poses):
        start = time.perf_counter()
        tracker.step(d, p)
        latencies.append(1000 * (time.perf_counter() - start))
    return sorted(latencies)


def run_speed(args: argparse.Namespace) -> int:
    import torch

    from synth.rig import default_rig
    from tracker.inference import Tracker
    from tracker.pipeline import SHIPPED

    directory = Path(args.checkpoints) if args.checkpoints else SHIPPED
    torch.set_num_threads(1)  # as `rewind track` streams
    rig = default_rig()
    detections, poses = synthetic_stream(args.frames)
    results = {}
    cascades = {"student": _cascade(directory, *_student_names(directory), hand_required=True),
                "onestep": _one_step(directory, hand_required=True),
                "teacher": _cascade(directory, "body-teacher", "hand-teacher", hand_required=True)}
    for name, method in cascades.items():
        if method is None:
            results[name] = {"missing": "no checkpoint"}
            continue
        tracker = Tracker(method.body, method.hand, rig, method.body_steps, method.hand_steps)
        latencies = streaming_latencies_ms(tracker, detections, poses)
        tracker.reset()
        start = time.perf_counter()
        tracker.run_offline(detections, poses)
        offline = time.perf_counter() - start
        results[name] = {"streaming_ms_per_frame_median": round(latencies[len(latencies) // 2], 3),
                         "streaming_ms_per_frame_p90": round(latencies[int(0.9 * len(latencies))], 3),
                         "offline_frames_per_s": round(args.frames / offline, 1),
                         "sample_steps": method.body_steps}
        print(f"{name}: {results[name]}")
    median = {name: r["streaming_ms_per_frame_median"] for name, r in results.items() if "missing" not in r}
    for name in ("onestep", "teacher"):
        if name in median and "student" in median:
            results[f"{name}_over_student_latency"] = round(median[name] / median["student"], 2)
    results["end_to_end"] = _end_to_end(args.clip, directory) if Path(args.clip).is_dir() else {"missing": args.clip}
    report = {"command": f"rewind benchmark speed --checkpoints {_shown(str(directory))} --frames {args.frames} "
                         f"--clip {args.clip}",
              "batch": 1, "torch_threads_cascade": 1,
              "machine": platform.platform(), "processor": platform.processor() or platform.machine(), **results}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


def _end_to_end(clip_dir: str, directory: Path) -> dict:
    """Stream a clip from its videos through every stage, one stereo frame at a time;
    the network runs on 2 threads, the cascade on 1 (its many small operations lose to
    a thread pool's hand-offs). Where the clip's gt.json names its person and the student
    reads a prior with bone lengths, the same frames also go through the cascade tracking
    that person, as tracked and held to their bone lengths (`--hold-bone-lengths`): what
    the profile and the hold add per frame."""
    import cv2
    import numpy as np
    import torch

    from body.clip import load_clip
    from tracker.bone_lengths import PRIORS_WITH_LENGTHS
    from tracker.frontend import EgoFrontEnd
    from tracker.inference import Tracker

    clip = load_clip(clip_dir)
    method = _cascade(directory, *_student_names(directory), hand_required=True)
    if method is None or clip.images is None:
        return {"missing": "student checkpoints or clip images"}
    frontend = EgoFrontEnd.load()
    detector = frontend.detector
    trackers = {"cascade": Tracker(method.body, method.hand, clip.rig, method.body_steps, method.hand_steps)}
    person = clip.gt.identity if clip.gt is not None else None
    if person is not None and method.body.config.prior in PRIORS_WITH_LENGTHS:
        for stage, hold in (("cascade_profile", False), ("cascade_held", True)):
            trackers[stage] = Tracker(method.body, method.hand, clip.rig, method.body_steps, method.hand_steps,
                                      hold_bone_lengths=hold)
            trackers[stage].reset(person)
    videos = [cv2.VideoCapture(str(clip.images[v])) for v in ("left", "right")]
    stages = {"decode": [], "prepare": [], "network": [], "keypoints": [], **{stage: [] for stage in trackers}}
    for t in range(len(clip)):
        marks = [time.perf_counter()]
        frames = np.stack([video.read()[1] for video in videos])
        marks.append(time.perf_counter())
        inputs = detector.prepare(frames)
        marks.append(time.perf_counter())
        torch.set_num_threads(2)
        heatmaps = detector.forward(inputs)["heatmaps"]
        marks.append(time.perf_counter())
        detections = frontend.detections(detector.keypoints(heatmaps, frames.shape[1:3]))[0]
        marks.append(time.perf_counter())
        torch.set_num_threads(1)
        with torch.no_grad():
            for tracker in trackers.values():
                tracker.step(torch.as_tensor(detections), torch.as_tensor(clip.camera_poses[t]))
                marks.append(time.perf_counter())
        for name, a, b in zip(stages, marks[:-1], marks[1:]):
            stages[name].append(1000 * (b - a))
    for video in videos:
        video.release()
    warm = slice(10, None)  # the first frames pay for allocations
    out = {f"{name}_ms_median": round(float(np.median(ms[warm])), 3) for name, ms in stages.items()}
    front = np.sum([stages[name] for name in ("decode", "prepare", "network", "keypoints")], axis=0)
    for stage in trackers:  # the stream as `rewind track` runs it, with each cascade
        total = (front + np.asarray(stages[stage]))[warm]
        suffix = stage.removeprefix("cascade")
        out.update({f"total{suffix}_ms_median": round(float(np.median(total)), 3),
                    f"total{suffix}_ms_p90": round(float(np.percentile(total, 90)), 3),
                    f"frames_per_s{suffix}": round(1000 / float(np.median(total)), 1)})
    out.update({"frames": len(clip), "image_size": [clip.rig.cameras[0].width, clip.rig.cameras[0].height],
                "network_input": list(detector.config.input_size)})
    print(f"end to end: {out}")
    return out
