#!/usr/bin/env bash
# Trains the models of the real-motion benchmark on this CPU within a CPU-hour budget per
# model, in resumable chunks: each run resumes from runs/NAME/model.pt, or, on a fresh
# machine, from the resume state shipped beside its weights (NAME.resume.pt), so a run
# survives any interruption and continues on another machine. Ships each run's best
# validation weights, its learning curve and its resume state to tracker/checkpoints/real-motion/.
# Needs the benchmark:
#   rewind synth dataset --out data/real-motion --config benchmarks/configs/real-motion.yaml
# ONLY=<name> trains just the runs whose name contains it; SHIP_ONLY=1 ships the runs'
# current state without training (to commit a run part-way).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/real-motion}
RUNS=${RUNS:-runs/real-motion}
SHIP=tracker/checkpoints/real-motion
ONLY=${ONLY:-}
SHIP_ONLY=${SHIP_ONLY:-}
common=(--data "$DATA" --batch-size 16 --window 32 --lr 1e-3 --validate-every 500)

ship() {  # ship NAME: the run's best weights, learning curve and resume state
  local name=$1
  mkdir -p "$SHIP"
  [[ -f "$RUNS/$name/best.pt" ]] || return 0
  cp "$RUNS/$name/best.pt" "$SHIP/$name.pt"
  cp "$RUNS/$name/metrics.jsonl" "$SHIP/$name.metrics.jsonl"
  cp "$RUNS/$name/model.pt" "$SHIP/$name.resume.pt"
}

run() {  # run NAME STEPS BUDGET_HOURS rewind-subcommand args...: train into RUNS/NAME, then ship it
  local name=$1 steps=$2 hours=$3; shift 3
  [[ -z "$ONLY" || "$name" == *"$ONLY"* ]] || return 0
  if [[ -z "$SHIP_ONLY" ]]; then
    mkdir -p "$RUNS/$name"
    if [[ ! -f "$RUNS/$name/model.pt" && -f "$SHIP/$name.resume.pt" ]]; then
      cp "$SHIP/$name.resume.pt" "$RUNS/$name/model.pt"
      cp "$SHIP/$name.pt" "$RUNS/$name/best.pt"
      cp "$SHIP/$name.metrics.jsonl" "$RUNS/$name/metrics.jsonl"
    fi
    rewind "$@" --steps "$steps" --budget-hours "$hours" --out "$RUNS/$name" "${common[@]}"
  fi
  ship "$name"
}

# Budgets (wall-clock hours of the run on this 2-core machine) and the steps planned to fit
# them, from the measured 0.12 s per step of the teacher size at batch 16 (0.135 with validation).
# The teacher's width (64) won an equal-time study against width 128 (scripts/teacher_size_study.sh).
run body-teacher 55000 2.25 train --part body --size teacher --prior exemplar --prior-dropout 0.3
