#!/usr/bin/env bash
# Reproduces the shipped segmentation model (src/imaginenav/checkpoints/perception_seg.safetensors)
# from a dataset folder made by `imaginenav world make` with train, val and test splits:
#
#   1. view sets: TRAIN_VIEWS views in the train houses (paths, random tilted poses, close-ups, far
#      views), VAL_VIEWS in the val houses (the same mix: the epoch is selected on them), TEST_VIEWS
#      in the test houses along shortest paths at camera height (the evaluation's fixed set)
#   2. training (LR-ASPP on MobileNetV3 from scratch, selected on val mIoU over the goal categories)
#   3. the fp16 export copied into the package (INSTALL=1)
#   4. evaluation: docs/perception.md, last line JSON (test mIoU, imagined views, ms per view)
#
# Every step resumes: view sets render only the shards not yet written, training continues after
# its last epoch checkpoint, so running the script again after an interruption continues.
# A smoke run:
#
#   DATASET=data/builtin TRAIN_VIEWS=400 VAL_VIEWS=100 TEST_VIEWS=100 EPOCHS=2 INSTALL=0 \
#     WORK=/tmp/perception_smoke scripts/train_perception.sh
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"   # cd to the repository root, .venv ready

DATASET="${DATASET:-data/builtin}"            # made by `imaginenav world make` (train, val, test splits)
WORK="${WORK:-data/perception}"               # view sets and the training folder
TRAIN_VIEWS="${TRAIN_VIEWS:-20000}"
VAL_VIEWS="${VAL_VIEWS:-2000}"
TEST_VIEWS="${TEST_VIEWS:-2000}"
IMAGINED="${IMAGINED:-500}"                   # warped views for miou_imagined_*
RESOLUTION="${RESOLUTION:-128}"               # rendered views and network input, pixels
ARCH="${ARCH:-lraspp_mobilenet_v3_small}"     # or lraspp_mobilenet_v3_large
EPOCHS="${EPOCHS:-30}"
BATCH_SIZE="${BATCH_SIZE:-32}"
LR="${LR:-0.002}"
USE_DEPTH="${USE_DEPTH:-0}"                   # 1: RGB-D input
THREADS="${THREADS:-2}"
DEVICE="${DEVICE:-cpu}"
MAX_MINUTES="${MAX_MINUTES:-}"                # stop (resumably) after the epoch past this many minutes
SEED="${SEED:-0}"
INSTALL="${INSTALL:-1}"                       # 1: copy the model into the package
REPORT="${REPORT:-docs/perception.md}"

IMAGINENAV=".venv/bin/imaginenav"
RUN="$WORK/run"
SHIPPED="src/imaginenav/checkpoints/perception_seg"
export LP_NUM_THREADS="${LP_NUM_THREADS:-1}" OMP_NUM_THREADS="$THREADS"

step() { echo "[perception $(date +%H:%M:%S)] $*" >&2; }

step "view sets in $WORK"
"$IMAGINENAV" perception make-views --dataset "$DATASET" --split train --views "$TRAIN_VIEWS" \
  --resolution "$RESOLUTION" --seed "$SEED" --out "$WORK/views_train"
"$IMAGINENAV" perception make-views --dataset "$DATASET" --split val --views "$VAL_VIEWS" \
  --resolution "$RESOLUTION" --seed "$SEED" --out "$WORK/views_val"
"$IMAGINENAV" perception make-views --dataset "$DATASET" --split test --views "$TEST_VIEWS" --poses path=1 \
  --resolution "$RESOLUTION" --seed "$SEED" --out "$WORK/views_test"

step "training $ARCH for $EPOCHS epochs in $RUN"
depth_flag="--no-use-depth"; [ "$USE_DEPTH" = 1 ] && depth_flag="--use-depth"
minutes_flag=(); [ -n "$MAX_MINUTES" ] && minutes_flag=(--max-minutes "$MAX_MINUTES")
"$IMAGINENAV" perception train --train-views "$WORK/views_train" --val-views "$WORK/views_val" --out-dir "$RUN" \
  --architecture "$ARCH" --input-size "$RESOLUTION" "$depth_flag" --epochs "$EPOCHS" --batch-size "$BATCH_SIZE" \
  --lr "$LR" --threads "$THREADS" --device "$DEVICE" --seed "$SEED" ${minutes_flag[@]+"${minutes_flag[@]}"}
# The trainer writes its summary to $RUN/summary.json too.
if ! grep -q '"finished": true' "$RUN/summary.json"; then
  step "training stopped before its last epoch: run the script again to resume"
  exit 3
fi

MODEL="$RUN/perception_seg"
if [ "$INSTALL" = 1 ]; then
  cp "$MODEL.safetensors" "$SHIPPED.safetensors"
  cp "$MODEL.json" "$SHIPPED.json"
  MODEL="$SHIPPED"
  step "installed $SHIPPED.safetensors"
fi

step "evaluation -> $REPORT"
"$IMAGINENAV" perception evaluate --checkpoint "$MODEL" --test-views "$WORK/views_test" --dataset "$DATASET" \
  --split test --imagined "$IMAGINED" --seed "$SEED" --out "$REPORT"
