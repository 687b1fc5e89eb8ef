#!/usr/bin/env bash
# The teacher's width, chosen on learning curves: width 64 and width 128 (the teacher size's
# 2 + 2 blocks otherwise) trained for the same wall-clock time on the real-motion benchmark,
# then their validation curves side by side in benchmarks/results/teacher_size.json.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/real-motion}
RUNS=${RUNS:-runs/sizes}
HOURS=${HOURS:-0.09}
common=(--data "$DATA" --batch-size 16 --window 32 --lr 1e-3 --validate-every 250 --steps 40000
        --budget-hours "$HOURS" --part body --prior exemplar --prior-dropout 0.3 --size teacher)
rewind train "${common[@]}" --out "$RUNS/dim64"
rewind train "${common[@]}" --dim 128 --out "$RUNS/dim128"
python -m benchmarks.training_curves "$RUNS/dim64" "$RUNS/dim128" --out benchmarks/results/teacher_size.json
