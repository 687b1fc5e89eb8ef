#!/usr/bin/env bash
# Teaches the shipped students to read the image front-end: fits the synthetic detector
# noise to the ego network's errors on the validation frames, builds the benchmark's
# train and val splits with that noise (2 clips per training identity), and fine-tunes
# the body and hand students on it (distilled from the same teachers), shipping them as
# tracker/checkpoints/{body,hand}-student-images.pt. Needs vision/checkpoints/ego.pt
# (scripts/train_frontends.sh) and the teachers' runs (scripts/train_checkpoints.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
FRAMES=${FRAMES:-data/frames}
DATA=${DATA:-data/synthetic-calibrated}
RUNS=${RUNS:-runs}
STEPS=${STEPS:-500}
CONFIG=benchmarks/configs/synthetic-calibrated.yaml

rewind vision calibrate --model vision/checkpoints/ego.pt --data "$FRAMES/ego-val" \
  --config benchmarks/configs/synthetic.yaml --out-config "$CONFIG" --train-clips 2
rewind synth dataset --out "$DATA" --config "$CONFIG" --splits train,val
for part in body hand; do
  rewind distill --teacher "$RUNS/$part-teacher/best.pt" --init "tracker/checkpoints/$part-student.pt" \
    --data "$DATA" --out "$RUNS/$part-student-images" --steps "$STEPS" \
    --batch-size 16 --window 32 --lr 3e-4 --validate-every 250
  cp "$RUNS/$part-student-images/best.pt" "tracker/checkpoints/$part-student-images.pt"
  cp "$RUNS/$part-student-images/metrics.jsonl" "tracker/checkpoints/$part-student-images.metrics.jsonl"
done
