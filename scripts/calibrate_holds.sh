#!/usr/bin/env bash
# Calibrates the bone hold (`rewind track --hold-bone-lengths`) of every shipped body student
# whose prior gives bone lengths, on the real-motion validation split: each model's error at
# each body joint and the lengths' softness are stored in its checkpoint (`rewind
# calibrate-hold`; the weights are unchanged). The images student is calibrated on the
# front-end's detections it was fine-tuned on (scripts/train_real_motion.sh,
# detect-split-ego-real-motion).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/real-motion}
for folder in tracker/checkpoints/real-motion tracker/checkpoints/real-motion-seed1; do
  for name in body-student-prior-exemplar body-student-prior-bones body-student-prior-exemplar-enrolment-noise \
              body-student-onestep-distilled; do
    rewind calibrate-hold --model "$folder/$name.pt" --data "$DATA" --split val
  done
done
rewind calibrate-hold --model tracker/checkpoints/real-motion/body-student-images-ego-real-motion.pt \
  --data "${DETECTED_REAL:-data/real-motion-detected-3}" --split val
