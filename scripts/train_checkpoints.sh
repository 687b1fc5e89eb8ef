#!/usr/bin/env bash
# Trains the checkpoints shipped in tracker/checkpoints/ on this CPU, one after another
# (each run resumes if interrupted, and a finished run is skipped); ships each run's best
# validation weights. Needs the benchmark:
#   rewind synth dataset --out data/synthetic --config benchmarks/configs/synthetic.yaml
# ONLY=<name> trains just the runs whose name contains it (e.g. ONLY=height).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/synthetic}
RUNS=${RUNS:-runs}
STEPS=${STEPS:-2000}
ONLY=${ONLY:-}
common=(--data "$DATA" --batch-size 16 --window 32 --lr 1e-3 --validate-every 250)

run() {  # run NAME rewind-subcommand args...: train into runs/NAME, then ship it
  local name=$1; shift
  [[ -z "$ONLY" || "$name" == *"$ONLY"* ]] || return 0
  rewind "$@" --steps "$STEPS" --out "$RUNS/$name" "${common[@]}"
  mkdir -p tracker/checkpoints
  cp "$RUNS/$name/best.pt" "tracker/checkpoints/$name.pt"
  cp "$RUNS/$name/metrics.jsonl" "tracker/checkpoints/$name.metrics.jsonl"
}

# REWIND: the cascade, its body model trained with the exemplar prior withheld from 30% of
# windows, so one model runs with or without a profile.
run body-teacher train --part body --size teacher --prior exemplar --prior-dropout 0.3
run hand-teacher train --part hand --size teacher
run body-student distill --teacher "$RUNS/body-teacher/best.pt"
run hand-student distill --teacher "$RUNS/hand-teacher/best.pt"
# Table 1: the per-frame regression baseline and the other identity priors.
run perframe-joint train --per-frame --part joint
for prior in height shape bones; do
  run "body-teacher-$prior" train --part body --size teacher --prior "$prior" --prior-dropout 0.3
  run "body-student-$prior" distill --teacher "$RUNS/body-teacher-$prior/best.pt"
done
# Table 2: the ablations (student size).
run body-nodiffusion train --part body --size student --no-diffusion
run hand-nodiffusion train --part hand --size student --no-diffusion
run body-onestep train --part body --size student --one-step
run hand-onestep train --part hand --size student --one-step
run joint-teacher train --part joint --size teacher
run joint-student distill --teacher "$RUNS/joint-teacher/best.pt"
