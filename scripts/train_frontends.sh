#!/usr/bin/env bash
# Trains the image front-ends shipped in vision/checkpoints/ on this CPU: renders their
# frame sets (skipped where already built; interrupted builds resume), trains the
# egocentric heatmap network and the photo network (each resumes if interrupted), and
# ships each run's best validation weights. ONLY=ego or ONLY=photo does one of them.
set -euo pipefail
cd "$(dirname "$0")/.."
CONFIG=${CONFIG:-benchmarks/configs/synthetic.yaml}
FRAMES=${FRAMES:-data/frames}
RUNS=${RUNS:-runs}
EGO_STEPS=${EGO_STEPS:-3500}
PHOTO_STEPS=${PHOTO_STEPS:-2500}
ONLY=${ONLY:-}

ship() {  # ship RUN NAME
  mkdir -p vision/checkpoints
  cp "$RUNS/$1/best.pt" "vision/checkpoints/$2.pt"
  cp "$RUNS/$1/metrics.jsonl" "vision/checkpoints/$2.metrics.jsonl"
}

if [[ -z "$ONLY" || "$ONLY" == ego ]]; then
  rewind synth frames --kind ego --split val --out "$FRAMES/ego-val" --config "$CONFIG" --per-identity 24
  rewind synth frames --kind ego --split train --out "$FRAMES/ego-train" --config "$CONFIG"
  rewind vision train --kind ego --data "$FRAMES/ego-train" --val-data "$FRAMES/ego-val" \
    --out "$RUNS/ego-heatmap" --steps "$EGO_STEPS" --batch-size 32 --lr 2e-3
  ship ego-heatmap ego
fi
if [[ -z "$ONLY" || "$ONLY" == photo ]]; then
  rewind synth frames --kind photo --split val --out "$FRAMES/photo-val" --config "$CONFIG" --per-identity 10
  rewind synth frames --kind photo --split train --out "$FRAMES/photo-train" --config "$CONFIG" --per-identity 16
  rewind vision train --kind photo --data "$FRAMES/photo-train" --val-data "$FRAMES/photo-val" \
    --out "$RUNS/photo-heatmap" --steps "$PHOTO_STEPS" --batch-size 16 --lr 2e-3
  ship photo-heatmap photo
fi
