#!/usr/bin/env bash
# The benchmark tables of the models trained by scripts/train_real_motion.sh, on the
# real-motion benchmark's test split and, beside it, its novel-motion split. First the
# enrolled exemplars of every test clip (photos of its exemplar poses through `enroll`),
# which the + Exemplar row of Table 1 tracks with. Results go to benchmarks/results/real-motion/.
# The enrolment trials on the validation split (enrolled-val*.json there) record their commands;
# the enrolment noise model that `rewind distill --exemplar-noise` trains with is fitted
# there too (enrolment-noise.json: `python -m benchmarks.enrolled_exemplars --split val
# --max-clips 24`, then `python -m benchmarks.enrolment_noise --split val --out ...`).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-data/real-motion}
CKPT=${CKPT:-tracker/checkpoints/real-motion}
OUT=benchmarks/results/real-motion
SEEDS=${SEEDS:-5}
# the models trained again with a second training seed (SEED=1 scripts/train_real_motion.sh):
# a row whose models are there too is reported over both seeds, ± half their range
SEED_CKPT=${SEED_CKPT:-tracker/checkpoints/real-motion-seed1}
second=()
[[ -d "$SEED_CKPT" ]] && second=(--seed-checkpoints "$SEED_CKPT")
for split in test test_novel; do
  python -m benchmarks.enrolled_exemplars --data "$DATA" --split "$split"
  cp "$DATA/$split/enrolled.json" "$OUT/enrolled-$split.json"  # the dataset is not committed; its scores are
  rewind benchmark table1 --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --split "$split" --seeds "$SEEDS" \
    --out "$OUT/table1-$split"
  rewind benchmark priors --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --split "$split" --seeds "$SEEDS" \
    --out "$OUT/priors-$split"
  rewind benchmark student-priors --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --split "$split" \
    --seeds "$SEEDS" --out "$OUT/student-priors-$split"
done
rewind benchmark ablation --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --seeds "$SEEDS" --out "$OUT/ablation"
rewind benchmark ablation --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --split test_novel --seeds "$SEEDS" \
  --out "$OUT/ablation-test_novel"
# from images: every test clip rendered again through the ego front-end (cached in data/frontend-cache)
python -m benchmarks.frontend --data "$DATA" --checkpoints "$CKPT" --seeds "$SEEDS" --out "$OUT/frontend"
rewind benchmark exemplars --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --seeds "$SEEDS" --out "$OUT/exemplars"
rewind benchmark length --data "$DATA" --checkpoints "$CKPT" "${second[@]}" --seeds "$SEEDS" --out "$OUT/length"
# the student cascades' streaming latency beside the earlier shipped student (no other job running)
python -m benchmarks.student_speed --dims 256 --cascades student,onestep --out benchmarks/results/student_speed_shipped.json
