#!/usr/bin/env bash
# Trains the checkpoints shipped in tracker/checkpoints/ on this CPU, one after another
# (each run resumes if interrupted); ships each run's best validation weights. Needs the benchmark:
#   rewind synth dataset --out data/synthetic --config benchmarks/configs/synthetic.yaml
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/synthetic}
RUNS=${RUNS:-runs}
STEPS=${STEPS:-2000}
common=(--data "$DATA" --batch-size 16 --window 32 --lr 1e-3 --validate-every 250)
rewind train --part body --size teacher --prior exemplar --prior-dropout 0.3 --steps "$STEPS" --out "$RUNS/body-teacher" "${common[@]}"
rewind train --part hand --size teacher --steps "$STEPS" --out "$RUNS/hand-teacher" "${common[@]}"
rewind distill --teacher "$RUNS/body-teacher/best.pt" --steps "$STEPS" --out "$RUNS/body-student" "${common[@]}"
rewind distill --teacher "$RUNS/hand-teacher/best.pt" --steps "$STEPS" --out "$RUNS/hand-student" "${common[@]}"
rewind train --per-frame --part joint --steps "$STEPS" --out "$RUNS/perframe-joint" "${common[@]}"
mkdir -p tracker/checkpoints
for run in body-teacher hand-teacher body-student hand-student perframe-joint; do
  cp "$RUNS/$run/best.pt" "tracker/checkpoints/$run.pt"
  cp "$RUNS/$run/metrics.jsonl" "tracker/checkpoints/$run.metrics.jsonl"
done
