#!/usr/bin/env bash
# Trains the models of the real-motion benchmark on this CPU within a CPU-hour budget per
# model, in resumable chunks: each run resumes from runs/NAME/model.pt, or, on a fresh
# machine, from the resume state shipped beside its weights (NAME.resume.pt, where it is
# within the 20 MB a committed file may have), so a run survives any interruption. Ships each run's best
# validation weights, its learning curve and its resume state to tracker/checkpoints/real-motion/.
# Needs the benchmark:
#   rewind synth dataset --out data/real-motion --config benchmarks/configs/real-motion.yaml
# ONLY=<glob> trains just the runs whose name matches it (ONLY=body-nodiffusion: that run;
# ONLY='*nodiffusion*': every regression run); SHIP_ONLY=1 ships the runs' current state
# without training (to commit a run part-way). SEED=1 RUNS=runs/real-motion-seed1
# SHIP=tracker/checkpoints/real-motion-seed1 trains the same runs with another training seed
# (`rewind benchmark ... --seed-checkpoints` reports each row over both seeds).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/real-motion}
RUNS=${RUNS:-runs/real-motion}
SHIP=${SHIP:-tracker/checkpoints/real-motion}
SEED=${SEED:-0}
ONLY=${ONLY:-}
SHIP_ONLY=${SHIP_ONLY:-}
common=(--data "$DATA" --batch-size 16 --window 32 --lr 1e-3 --validate-every 500 --seed "$SEED")

MAX_SHIPPED_BYTES=$((20 * 1000 * 1000))  # a committed file's limit

ship() {  # ship NAME: the run's best weights, learning curve and resume state
  local name=$1
  mkdir -p "$SHIP"
  [[ -f "$RUNS/$name/best.pt" ]] || return 0
  cp "$RUNS/$name/best.pt" "$SHIP/$name.pt"
  # weights over 8 MB are shipped xz-compressed (lossless; the loader reads them as they are)
  if (( $(stat -c %s "$SHIP/$name.pt") > 8 * 1000 * 1000 )); then
    xz -9e -T1 -c "$SHIP/$name.pt" > "$SHIP/$name.pt.xz" && mv "$SHIP/$name.pt.xz" "$SHIP/$name.pt"
  fi
  cp "$RUNS/$name/metrics.jsonl" "$SHIP/$name.metrics.jsonl"
  # a resume state holds the optimiser's moments too (3x the weights): one over the limit
  # stays in RUNS, and the run resumes from there on this machine only
  if (( $(stat -c %s "$RUNS/$name/model.pt") <= MAX_SHIPPED_BYTES )); then
    cp "$RUNS/$name/model.pt" "$SHIP/$name.resume.pt"
  else
    rm -f "$SHIP/$name.resume.pt"
    echo "$name: resume state over 20 MB, kept in $RUNS/$name only" >&2
  fi
}

run() {  # run NAME STEPS BUDGET_HOURS rewind-subcommand args...: train into RUNS/NAME, then ship it
  # (the run's own args come after the common ones, so they override them); THREADS=N run ...
  # trains on N threads (default 2, both cores)
  local name=$1 steps=$2 hours=$3 command=$4; shift 4
  [[ -z "$ONLY" || "$name" == $ONLY ]] || return 0
  if [[ -z "$SHIP_ONLY" ]]; then
    mkdir -p "$RUNS/$name"
    if [[ ! -f "$RUNS/$name/model.pt" && -f "$SHIP/$name.resume.pt" ]]; then
      cp "$SHIP/$name.resume.pt" "$RUNS/$name/model.pt"
      cp "$SHIP/$name.pt" "$RUNS/$name/best.pt"
      cp "$SHIP/$name.metrics.jsonl" "$RUNS/$name/metrics.jsonl"
    fi
    OMP_NUM_THREADS=${THREADS:-2} rewind "$command" "${common[@]}" --steps "$steps" --budget-hours "$hours" --out "$RUNS/$name" "$@"
  fi
  ship "$name"
}

# Budgets (wall-clock hours of the run on this 2-core machine) and the steps planned to fit
# them, from measured step times at batch 16 with validation: 0.135 s for the teacher size,
# 0.32 s for distilling the paper-size student.
# The teacher's width (64) won an equal-time study against width 128 (scripts/teacher_size_study.sh).
run body-teacher 55000 2.25 train --part body --size teacher --prior exemplar --prior-dropout 0.3
# The student is the paper's size: the widest that streams within 8 ms per frame and 2.5x the
# earlier shipped student (python -m benchmarks.student_speed). It inherits the teacher's prior.
# Its first run, at lr 1e-3 without gradient clipping, diverged after step 10,000; this one
# clips the gradient (the default now) and halves the learning rate.
run body-student 22000 2.0 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 5e-4
# The hand teacher: 22,000 steps planned in 1.5 h, from 0.227 s per step measured alone on
# 60 steps. Trained on the true upper body, as in the paper. Its budget is 1.75 h: steps
# 4,500-5,000 took 11 minutes instead of 2, with another job on the cores.
run hand-teacher 22000 1.75 train --part hand --size teacher
# The hand student on the true upper body, as in the paper: the paper's size, distilled from
# the hand teacher at the body student's learning rate, 4,000 steps planned in 0.8 h from
# 0.70 s per step (the first 500, alone; replanned from 5,000 at step 1,000, before the late
# loss weights). A budget that fits the session it ran in, not convergence. The cascade's
# hand student (hand-student, below) is this one fine-tuned on the body student's upper bodies.
run hand-student-true-upper 4000 0.8 distill --teacher "$SHIP/hand-teacher.pt" --size paper-student --lr 5e-4
# The ablation's Sep. Body-Hand row: the hand teacher's network and steps without its
# upper-body condition (hand MPJPE is wrist-relative, so it compares with the Multi-Step row's
# hands). On one thread, beside the benchmarks: 4.0 h for the hand teacher's 22,000 steps
# (0.6 s per step over its first 1,000 beside an enrolment, against the hand teacher's
# 0.24 s alone on two threads).
# Steps 8,500-22,000 ran alone on both cores (0.27 s per step): the same line with THREADS=2.
THREADS=1 run hand-separate 22000 4.0 train --part hand --size teacher --no-upper-body
# Its one-step student, so that the Sep. Body-Hand row also compares one-step hands with the
# cascade's: distilled as the true-upper hand student is (same size, learning rate and
# steps), from the teacher without the upper body. Its steps ran at 1.03 s, not 0.70, so
# the 0.8 h budget ran out at step 2,804; raised to 1.2 h to fit the 4,000 planned steps.
run hand-student-separate 4000 1.2 distill --teacher "$SHIP/hand-separate.pt" --size paper-student --lr 5e-4
# The baselines of Table 1 and the ablations, within smaller budgets. Each trains on one
# thread, which leaves the other core free for other work; steps planned from 60 steps measured
# alone on one thread: 0.20 s (body regression at the teacher's size), 0.56 s (per-frame
# regression), 0.42 s (hand regression at the teacher's size), with a margin for validation.
# No Diffusion is the teacher's network and training without the diffusion (its learning curve
# compares with the teacher's at equal steps).
THREADS=1 run body-nodiffusion 13000 0.9 train --part body --size teacher --prior exemplar --prior-dropout 0.3 --no-diffusion
THREADS=1 run perframe-joint 2800 0.5 train --part joint --per-frame
THREADS=1 run hand-nodiffusion 3000 0.4 train --part hand --size teacher --no-diffusion
# The identity priors compared in one model family: No Diffusion, trained as body-nodiffusion
# is (same steps, budget and prior dropout) with the height, shape or bone-length prior in
# place of the exemplars. A diffusion teacher and student per prior would take 4.25 h each.
for prior in height shape bones; do
  run "body-nodiffusion-$prior" 13000 0.9 train --part body --size teacher --prior "$prior" --prior-dropout 0.3 --no-diffusion
done
# The ablation's No Diffusion Distill. row: the student's network, prior and learning rate,
# trained directly as a one-step model (at k = K, on the data losses alone) with no teacher.
# No Diffusion's 13,000 steps, planned in 0.9 h from the distilled student's 0.28 s per step;
# they ran at 0.41 s (500 steps alone on both cores), so the budget was raised to 1.6 h at
# step 1,500 to fit them. It compares with the distilled student at equal steps on their
# learning curves.
run body-onestep 13000 1.6 train --part body --size paper-student --prior exemplar --prior-dropout 0.3 --one-step --lr 5e-4
# The student whose frame encoder also reads the identity feature (`--frame-identity`: added
# to every joint token, not only through the temporal layer's AdaIN): the shipped student
# fine-tuned with that path zero-initialised, 4,000 steps at lr 2e-4 planned in 0.6 h from
# 0.46 s per step (the first 2,000, alone). Beside it the same fine-tune without the path:
# the control that tells what the path does from what 4,000 more steps do.
run body-student-frame-identity 4000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2e-4 --frame-identity --init "$SHIP/body-student.pt"
run body-student-finetuned 4000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2e-4 --init "$SHIP/body-student.pt"
# The students distilled towards the teacher's one-step estimate (`--distill-target one-step`:
# its estimate at k = K, the mean of its draws, which beats its own 10 steps here) in place of
# SDS's re-noised draw: the Sep. Body-Hand hand student and the body student fine-tuned from
# their SDS selves at lr 2e-4, as the fine-tunes above. The hand's 3,000 steps are planned in
# 0.9 h from the 1.03 s per step its SDS run took; the body's 4,000 in 0.6 h as above.
# The hand's 0.9 h ran out at step 2,959 (1.06 s per step), its validation still falling and
# its raised late loss weights not yet run: replanned there, before any late step, to 5,000
# steps in 1.8 h (the 2,041 more at up to 1.5 s per step).
run hand-student-separate-onestep-distilled 5000 1.8 distill --teacher "$SHIP/hand-separate.pt" --size paper-student --lr 2e-4 --init "$SHIP/hand-student-separate.pt" --distill-target one-step
run body-student-onestep-distilled 4000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2e-4 --init "$SHIP/body-student.pt" --distill-target one-step
# The shipped hand student annealed: 1,500 more steps distilled as it was, its rate falling on a
# half cosine from 2e-4 to 0 (`--lr-decay cosine`). At its constant rate its validation sat at
# 30.4-31.0 mm from step 2,500 to 4,500, and only the late stage's tenth of the rate (its last
# 25 steps) moved it, to 29.5. Planned in 0.6 h from 1.1 s per step.
run hand-student-separate-annealed 1500 0.6 distill --teacher "$SHIP/hand-separate.pt" --size paper-student --lr 2e-4 --lr-decay cosine --init "$SHIP/hand-student-separate-onestep-distilled.pt" --distill-target one-step
# Table 1a's priors in the student's family (`rewind benchmark student-priors`): the shipped body
# student fine-tuned once per prior, its prior encoder fresh (`--prior`), distilled towards the
# exemplar teacher's one-step estimate (the teacher reading its own exemplars); and once keeping
# its exemplars, the control that tells what a prior does from what the steps do. 2,000 steps
# each at lr 2e-4 on a half cosine, planned in 0.35 h from 0.43 s per step alone; on one
# thread beside the benchmarks they took 0.7 s, and the control's 0.35 h ran out at step
# 1,973, before its late steps: replanned there to 0.6 h, before any of the others started.
# (The control and + Height's first 1,000 steps trained on one thread, the rest on both.)
for prior in exemplar height shape bones; do
  run "body-student-prior-$prior" 2000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2e-4 --lr-decay cosine --init "$SHIP/body-student-onestep-distilled.pt" --distill-target one-step --prior "$prior"
done
# (Every run of this loop and the next is trained with the second seed too, from that seed's
# student and teacher: SEED=1 ... ONLY='body-student-prior-*'; the exemplar runs on one
# thread, the others on both cores.)
# + Exemplar as enrolment gives it, in training too: the control's 2,000 steps, its training
# exemplars corrupted by the noise model fitted to enrolment on the validation split
# (`python -m benchmarks.enrolment_noise --split val --out benchmarks/results/real-motion/enrolment-noise.json`,
# after `python -m benchmarks.enrolled_exemplars --split val --max-clips 24`), which the
# tables never read. The teacher reads the true exemplars.
run body-student-prior-exemplar-enrolment-noise 2000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2e-4 --lr-decay cosine --init "$SHIP/body-student-onestep-distilled.pt" --distill-target one-step --prior exemplar --exemplar-noise benchmarks/results/real-motion/enrolment-noise.json
# Exemplar attention: the control's 2,000 steps with every temporal layer also attending from
# each frame to the exemplars one by one (`--exemplar-attention`, zero-initialised, so it
# starts as the student it fine-tunes); the max-pooled feature through AdaIN stays.
run body-student-prior-exemplar-attention 2000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2e-4 --lr-decay cosine --init "$SHIP/body-student-onestep-distilled.pt" --distill-target one-step --prior exemplar --exemplar-attention
# A hand student of the teacher's own size (dim 64, two Graph Transformer blocks, two
# temporal layers over 20 frames): sampled once, the teacher's network beats the paper-width
# hand student (29.2 mm hand against 32.4 on test) and streams faster (`rewind benchmark
# speed`: onestep 0.73x the student). It starts from the teacher and is distilled towards its
# one-step estimate, at lr 2e-4 on a half cosine; 1,500 steps.
run hand-student-separate-teacher-size 1500 0.6 distill --teacher "$SHIP/hand-separate.pt" --size teacher --lr 2e-4 --lr-decay cosine --init "$SHIP/hand-separate.pt" --distill-target one-step
# The hand student fine-tuned on noisy upper bodies (a 3 cm offset per window and keypoint,
# like the body model's errors in the cascade), from the true-upper hand student: kept only if
# the cascade's hand MPJPE gains. 1,600 steps planned in 0.35 h from 0.70 s per step. It did
# not gain (the ablation's row: 48.5 mm hand against 48.8), so its 8.4 MB of weights are not
# committed (.gitignore): this line rebuilds them for that row.
run hand-student-noisy-upper 1600 0.35 distill --teacher "$SHIP/hand-teacher.pt" --size paper-student --lr 5e-4 --init "$SHIP/hand-student-true-upper.pt" --upper-noise 0.03
# The students fine-tuned on what the image front-end sees: the ego network's detections on
# every 2nd training clip rendered again (480 clips, 10 s each on one core, two at once) and on
# every validation clip (`rewind vision detect-split`), from the shipped students at half
# their learning rate. (Every 6th clip, 160, left the body student 43 mm off in its upper
# body on its training clips against 70 mm on validation: too few clips.)
DETECTED=${DETECTED:-data/real-motion-detected-2}
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "detect-split" == $ONLY ) ]]; then
  rewind vision detect-split --model vision/checkpoints/ego.pt --data "$DATA" --split train --every 2 --workers 2 --out "$DETECTED"
  rewind vision detect-split --model vision/checkpoints/ego.pt --data "$DATA" --split val --out "$DETECTED"
fi
# The cascade's hand student: the one on the true upper body fine-tuned on the body student's
# own upper bodies (`rewind predict-upper` stores them with the data; the distillation's
# teacher still reads the true upper body), kept because the cascade's hand MPJPE gains
# (48.8 -> 39.0 mm on the test split). On one thread, beside other work: 1,500 steps planned
# in 0.5 h from 1.15 s per step (60 steps measured on one thread); it trained as
# runs/real-motion/hand-student-predicted-upper and was renamed on shipping.
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "hand-student" == $ONLY ) ]]; then
  rewind predict-upper --body "$SHIP/body-student.pt" --data "$DATA" --splits train,val
fi
THREADS=1 run hand-student 1500 0.5 distill --teacher "$SHIP/hand-teacher.pt" --size paper-student --lr 5e-4 --init "$SHIP/hand-student-true-upper.pt" --upper-from predicted
# The body student fine-tuned on the front-end's detections (the detect-split data above), at
# half its learning rate: 7,500 steps planned in 0.75 h from 0.32 s per distillation step.
run body-student-images 7500 0.75 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2.5e-4 --init "$SHIP/body-student.pt" --data "$DETECTED"
# The hand student fine-tuned the same way: on the front-end's detections, given the upper
# bodies body-student-images makes from them (`rewind predict-upper` on the detect-split
# data). On one thread, beside the tests: 1,500 steps planned in 0.5 h from 1.2 s per step
# (the hand student's fine-tune on one thread, above).
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "hand-student-images" == $ONLY ) ]]; then
  rewind predict-upper --body "$SHIP/body-student-images.pt" --data "$DETECTED" --splits train,val
fi
THREADS=1 run hand-student-images 1500 0.5 distill --teacher "$SHIP/hand-teacher.pt" --size paper-student --lr 2.5e-4 --init "$SHIP/hand-student.pt" --data "$DETECTED" --upper-from predicted
# The body student `rewind track` runs on images: body-student-images fine-tuned on the
# detections of the ego network fine-tuned on the real-motion renders
# (vision/checkpoints/ego-real-motion.pt, scripts/train_frontends.sh): every 2nd clip of
# the first 16 of the 30 training shards (256 clips: the whole split took 4.4 minutes a
# pair of shards that day, more than there was time for) and every validation clip;
# 3,000 steps at lr 2.5e-4 on a half cosine, planned in 0.6 h from 0.45 s per step. (Its
# detections were made with that network's run folder, runs/ego-heatmap-real-motion/best.pt:
# the same file.)
DETECTED_REAL=${DETECTED_REAL:-data/real-motion-detected-3}
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "detect-split-ego-real-motion" == $ONLY ) ]]; then
  rewind vision detect-split --model vision/checkpoints/ego-real-motion.pt --data "$DATA" --split train --every 2 --shards 16 --workers 2 --out "$DETECTED_REAL"
  rewind vision detect-split --model vision/checkpoints/ego-real-motion.pt --data "$DATA" --split val --workers 2 --out "$DETECTED_REAL"
fi
run body-student-images-ego-real-motion 3000 0.6 distill --teacher "$SHIP/body-teacher.pt" --size paper-student --lr 2.5e-4 --lr-decay cosine --init "$SHIP/body-student-images.pt" --data "$DETECTED_REAL"
# The hand student fine-tuned on the same detections, given the upper bodies that
# body-student-images-ego-real-motion makes from them: from hand-student-images, 1,500 steps
# at lr 2.5e-4 on a half cosine, on both cores, planned in 0.4 h from 1.2 s per step on one
# thread (above).
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "hand-student-images-ego-real-motion" == $ONLY ) ]]; then
  rewind predict-upper --body "$SHIP/body-student-images-ego-real-motion.pt" --data "$DETECTED_REAL" --splits train,val
fi
run hand-student-images-ego-real-motion 1500 0.4 distill --teacher "$SHIP/hand-teacher.pt" --size paper-student --lr 2.5e-4 --lr-decay cosine --init "$SHIP/hand-student-images.pt" --data "$DETECTED_REAL" --upper-from predicted
# The one-step model's pair fine-tuned the same way, from the shipped body teacher and
# hand-separate at half their learning rate, on both cores. Their detections are those of
# the first SHARDS_PART of the 30 training shards (every 2nd clip, as above) and every
# validation clip, in a folder of their own: the whole split took 3 minutes a shard on the
# day they ran, more than the session had. 5,000 body steps planned in 0.5 h, from 0.135 s
# per step measured alone on a fast day, with a margin. The hand: 1,000 steps planned in
# 0.2 h from 0.27 s, replanned at step 1,000 to 4,000 steps in 0.4 h (0.31 s per step
# measured), its validation MPJPE still falling 11% per 500 steps (the first plan's raised
# late loss weights had run over its steps 995-1,000 by then).
DETECTED_PART=${DETECTED_PART:-data/real-motion-detected-2-part}
SHARDS_PART=12
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "detect-split-part" == $ONLY ) ]]; then
  rewind vision detect-split --model vision/checkpoints/ego.pt --data "$DATA" --split train --every 2 --shards "$SHARDS_PART" --workers 2 --out "$DETECTED_PART"
  rewind vision detect-split --model vision/checkpoints/ego.pt --data "$DATA" --split val --out "$DETECTED_PART"
fi
run body-teacher-images 5000 0.5 train --part body --size teacher --prior exemplar --prior-dropout 0.3 --lr 5e-4 --init "$SHIP/body-teacher.pt" --data "$DETECTED_PART"
run hand-separate-images 4000 0.4 train --part hand --size teacher --no-upper-body --lr 5e-4 --init "$SHIP/hand-separate.pt" --data "$DETECTED_PART"
# The shipped student's body model (`body-student-onestep-distilled`) fine-tuned the same
# way, on the detect-split-part data, distilled towards the one-step estimate of the teacher
# fine-tuned on those detections (body-teacher-images: a teacher that reads them as the
# student does, where body-student-images learned from the simulated keypoints' teacher):
# 4,000 steps at lr 2.5e-4 on a half cosine, planned in 0.6 h from 0.45 s per step (the
# student-priors fine-tunes' distillation on both cores). It did not gain (from images on the
# test split 77.6 mm MPJPE body against body-student-images' 74.7; best validation 73.2
# against 70.0: 192 clips against 480), so its weights are not committed (.gitignore).
run body-student-onestep-distilled-images 4000 0.6 distill --teacher "$SHIP/body-teacher-images.pt" --size paper-student --lr 2.5e-4 --lr-decay cosine --init "$SHIP/body-student-onestep-distilled.pt" --distill-target one-step --data "$DETECTED_PART"
# The baseline that ignores the cameras: the training split's mean pose in the device's
# frame, which `rewind track --model mean-pose` places at every frame's device pose (no
# training: a few seconds).
if [[ -z "$SHIP_ONLY" && ( -z "$ONLY" || "mean-pose" == $ONLY ) ]]; then
  rewind mean-pose --data "$DATA" --out "$SHIP/mean-pose.json"
fi
