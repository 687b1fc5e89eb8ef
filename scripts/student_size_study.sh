#!/usr/bin/env bash
# The student's width, chosen on learning curves within the speed limit: students of the
# widths that stream within 8 ms per frame and 2.5x the shipped student
# (python -m benchmarks.student_speed) distilled from the real-motion body teacher for
# the same wall-clock time; their validation curves in benchmarks/results/student_size.json.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/real-motion}
RUNS=${RUNS:-runs/student-sizes}
HOURS=${HOURS:-0.15}
TEACHER=${TEACHER:-tracker/checkpoints/real-motion/body-teacher.pt}
DIMS=${DIMS:-64 128 256}
common=(--data "$DATA" --batch-size 16 --window 32 --lr 1e-3 --validate-every 250 --steps 40000
        --budget-hours "$HOURS" --teacher "$TEACHER")
runs=()
for dim in $DIMS; do
  rewind distill "${common[@]}" --dim "$dim" --out "$RUNS/dim$dim"
  runs+=("$RUNS/dim$dim")
done
python -m benchmarks.training_curves "${runs[@]}" --out benchmarks/results/student_size.json
