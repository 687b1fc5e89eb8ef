#!/usr/bin/env bash
# Trains the image front-ends shipped in vision/checkpoints/ on this CPU: renders their
# frame sets (skipped where already built; interrupted builds resume), trains the
# egocentric heatmap network on the synthetic identities (ego), fine-tunes it on the
# real-motion benchmark's (ego-real-motion, the one `rewind track` runs) and trains the
# photo network (each run resumes if interrupted), and ships each run's best validation
# weights. ONLY=ego, ONLY=ego-real-motion or ONLY=photo does one of them.
set -euo pipefail
cd "$(dirname "$0")/.."
CONFIG=${CONFIG:-benchmarks/configs/synthetic.yaml}
FRAMES=${FRAMES:-data/frames}
FRAMES_REAL=${FRAMES_REAL:-data/frames-real-motion}
RUNS=${RUNS:-runs}
EGO_STEPS=${EGO_STEPS:-3500}
EGO_REAL_STEPS=${EGO_REAL_STEPS:-2000}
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
# The synthetic identities' network fine-tuned on renders of the real-motion benchmark's
# (their real styled motion: crouches, kicks, dances; 15,360 stereo frames, 48 from each
# of 2 clips of its first 160 training identities), validated on its validation
# identities, at half the learning rate: 2,000 steps, 21 minutes on both cores.
if [[ -z "$ONLY" || "$ONLY" == ego-real-motion ]]; then
  REAL=benchmarks/configs/real-motion.yaml
  rewind synth frames --kind ego --split val --out "$FRAMES_REAL/ego-val" --config "$REAL" --per-identity 24
  rewind synth frames --kind ego --split train --out "$FRAMES_REAL/ego-train" --config "$REAL" --identities 160
  rewind vision train --kind ego --data "$FRAMES_REAL/ego-train" --val-data "$FRAMES_REAL/ego-val" \
    --out "$RUNS/ego-heatmap-real-motion" --steps "$EGO_REAL_STEPS" --batch-size 32 --lr 1e-3 \
    --init vision/checkpoints/ego.pt
  ship ego-heatmap-real-motion ego-real-motion
fi
if [[ -z "$ONLY" || "$ONLY" == photo ]]; then
  rewind synth frames --kind photo --split val --out "$FRAMES/photo-val" --config "$CONFIG" --per-identity 10
  rewind synth frames --kind photo --split train --out "$FRAMES/photo-train" --config "$CONFIG" --per-identity 16
  rewind vision train --kind photo --data "$FRAMES/photo-train" --val-data "$FRAMES/photo-val" \
    --out "$RUNS/photo-heatmap" --steps "$PHOTO_STEPS" --batch-size 16 --lr 2e-3
  ship photo-heatmap photo
fi
