#!/usr/bin/env bash
# Reproduces the shipped segmentation model (src/imaginenav/checkpoints/perception_seg.safetensors)
# from a dataset folder with train and val splits (DATASET) and the benchmark's test houses
# (TEST_DATASET, made by `imaginenav eval --benchmark standard` or `world make` with its settings):
#
#   0. houses (when DATASET has no train / val split yet): TRAIN_HOUSES and VAL_HOUSES, world seed
#      SEED, so the train and val houses are disjoint from each other and from the test houses
#   1. view sets: TRAIN_VIEWS views in the train houses (paths, random tilted poses, close-ups, far
#      views), VAL_VIEWS in the val houses (the same mix: the epoch is selected on them), TEST_VIEWS
#      in the test houses along shortest paths at camera height (the evaluation's fixed set)
#   2. training (LR-ASPP on MobileNetV3 from scratch, selected on val mIoU over the goal categories)
#      in $WORK/run; with STAGE2=1 a second, RGB-D stage started from the RGB model's best epoch
#      ($WORK/run_rgbd; its depth input starts at zero weight, some views' depth is blanked so that
#      it still reads a view without depth): tried, not shipped (README, Perception)
#   3. the fp16 export copied into the package (INSTALL=1)
#   4. the detector's thresholds chosen on CALIBRATION_EPISODES val episodes (max_distance by
#      replaying views, min_pixels by NAVIGATE's success rate over the same episodes) and written into the
#      checkpoint's JSON: docs/perception_calibration.md
#   5. evaluation on the test houses: docs/perception.md, last line JSON (test mIoU, imagined views,
#      ms per view)
#
# Every step resumes: view sets render only the shards not yet written, training continues after
# its last epoch checkpoint, calibration episodes already recorded are kept, so running the script
# again after an interruption continues. A smoke run:
#
#   DATASET=/tmp/perception_smoke/world TRAIN_HOUSES=2 VAL_HOUSES=1 TEST_DATASET=/tmp/perception_smoke/world \
#     TEST_SPLIT=val TRAIN_VIEWS=400 VAL_VIEWS=100 TEST_VIEWS=100 EPOCHS=2 CALIBRATION_EPISODES=2 INSTALL=0 \
#     WORK=/tmp/perception_smoke REPORT=/tmp/perception_smoke/perception.md scripts/train_perception.sh
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"   # cd to the repository root, .venv ready

DATASET="${DATASET:-data/perception/world}"   # train and val splits (made here when missing)
TRAIN_HOUSES="${TRAIN_HOUSES:-40}"
VAL_HOUSES="${VAL_HOUSES:-10}"
TEST_DATASET="${TEST_DATASET:-data/benchmark}" # the standard protocol's test houses
TEST_SPLIT="${TEST_SPLIT:-test}"
WORK="${WORK:-data/perception}"               # view sets, the training folder, calibration episodes
TRAIN_VIEWS="${TRAIN_VIEWS:-20000}"
VAL_VIEWS="${VAL_VIEWS:-2000}"
TEST_VIEWS="${TEST_VIEWS:-2000}"
IMAGINED="${IMAGINED:-500}"                   # warped views for miou_imagined_*
RESOLUTION="${RESOLUTION:-128}"               # rendered views and network input, pixels
ARCH="${ARCH:-lraspp_mobilenet_v3_small}"     # or lraspp_mobilenet_v3_large
EPOCHS="${EPOCHS:-12}"
BATCH_SIZE="${BATCH_SIZE:-32}"
LR="${LR:-0.002}"
USE_DEPTH="${USE_DEPTH:-0}"                   # 1: RGB-D input in stage 1 already
STAGE2="${STAGE2:-0}"                         # 1: the RGB-D second stage (tried, not shipped: README, Perception)
EPOCHS2="${EPOCHS2:-6}"
LR2="${LR2:-0.001}"
DEPTH_DROPOUT="${DEPTH_DROPOUT:-0.15}"        # share of stage-2 training views with their depth blanked
CLASS_WEIGHT_POWER2="${CLASS_WEIGHT_POWER2:-0.25}"  # stage 2's class weights: frequency ** -power (stage 1: 0.5)
THREADS="${THREADS:-2}"
DEVICE="${DEVICE:-cpu}"
MAX_MINUTES="${MAX_MINUTES:-}"                # stop (resumably) after the epoch past this many minutes
SEED="${SEED:-0}"
VIEW_WORKERS="${VIEW_WORKERS:-2}"             # processes rendering view-set shards
CALIBRATION_EPISODES="${CALIBRATION_EPISODES:-60}"
NAVIGATE="${NAVIGATE:-imaginenav}"            # min_pixels chosen by this method's val success rate ('' : by F0.5 of the replay)
NAVIGATE_MIN_PIXELS="${NAVIGATE_MIN_PIXELS:-240,640,960,1280}"
TRAJECTORIES="${TRAJECTORIES:-docs/eval/standard/results.jsonl}"   # test rows with the detection audit, if there
INSTALL="${INSTALL:-1}"                       # 1: copy the model into the package
REPORT="${REPORT:-docs/perception.md}"
CALIBRATION_REPORT="${CALIBRATION_REPORT:-$(dirname "$REPORT")/perception_calibration.md}"

IMAGINENAV=".venv/bin/imaginenav"
RUN="$WORK/run"
SHIPPED="src/imaginenav/checkpoints/perception_seg"
export LP_NUM_THREADS="${LP_NUM_THREADS:-1}" OMP_NUM_THREADS="$THREADS"

step() { echo "[perception $(date +%H:%M:%S)] $*" >&2; }

for split in train val; do
  houses=$TRAIN_HOUSES; [ "$split" = val ] && houses=$VAL_HOUSES
  if [ ! -f "$DATASET/$split/manifest.json" ]; then
    step "houses: $split ($houses) in $DATASET"
    episodes=(--episodes-per-house 4); [ "$split" = val ] && episodes=(--episodes-per-category 2)
    "$IMAGINENAV" world make --split "$split" --houses "$houses" "${episodes[@]}" --seed "$SEED" --out "$DATASET" --overwrite
  fi
done

if [ ! -f "$TEST_DATASET/$TEST_SPLIT/manifest.json" ] && [ "$TEST_DATASET" = data/benchmark ]; then
  step "the standard protocol's test houses in $TEST_DATASET (its settings: eval/benchmarks.py)"
  "$IMAGINENAV" world make --split test --houses 50 --episodes-per-category 4 --seed 0 --out "$TEST_DATASET"
fi

step "view sets in $WORK"
"$IMAGINENAV" perception make-views --dataset "$DATASET" --split train --views "$TRAIN_VIEWS" \
  --resolution "$RESOLUTION" --seed "$SEED" --workers "$VIEW_WORKERS" --out "$WORK/views_train"
"$IMAGINENAV" perception make-views --dataset "$DATASET" --split val --views "$VAL_VIEWS" \
  --resolution "$RESOLUTION" --seed "$SEED" --workers "$VIEW_WORKERS" --out "$WORK/views_val"
"$IMAGINENAV" perception make-views --dataset "$TEST_DATASET" --split "$TEST_SPLIT" --views "$TEST_VIEWS" --poses path=1 \
  --resolution "$RESOLUTION" --seed "$SEED" --workers "$VIEW_WORKERS" --out "$WORK/views_test"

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
if [ "$STAGE2" = 1 ]; then
  step "stage 2: RGB-D from $RUN/best_val for $EPOCHS2 epochs in $WORK/run_rgbd"
  "$IMAGINENAV" perception train --train-views "$WORK/views_train" --val-views "$WORK/views_val" --out-dir "$WORK/run_rgbd" \
    --architecture "$ARCH" --input-size "$RESOLUTION" --use-depth --depth-dropout "$DEPTH_DROPOUT" --init-from "$RUN/best_val" \
    --class-weight-power "$CLASS_WEIGHT_POWER2" --epochs "$EPOCHS2" --batch-size "$BATCH_SIZE" --lr "$LR2" \
    --threads "$THREADS" --device "$DEVICE" --seed "$SEED" ${minutes_flag[@]+"${minutes_flag[@]}"}
  if ! grep -q '"finished": true' "$WORK/run_rgbd/summary.json"; then
    step "stage 2 stopped before its last epoch: run the script again to resume"
    exit 3
  fi
  MODEL="$WORK/run_rgbd/perception_seg"
fi
if [ "$INSTALL" = 1 ]; then
  cp "$MODEL.safetensors" "$SHIPPED.safetensors"
  cp "$MODEL.json" "$SHIPPED.json"
  MODEL="$SHIPPED"
  step "installed $SHIPPED.safetensors"
fi

step "detector thresholds on $CALIBRATION_EPISODES val episodes -> $CALIBRATION_REPORT"
"$IMAGINENAV" perception calibrate --checkpoint "$MODEL" --dataset "$DATASET" --split val \
  --episodes "$CALIBRATION_EPISODES" --work "$WORK/calibration" --seed "$SEED" --out "$CALIBRATION_REPORT" \
  ${NAVIGATE:+--navigate "$NAVIGATE" --navigate-min-pixels "$NAVIGATE_MIN_PIXELS"}

step "evaluation -> $REPORT"
trajectories=(); [ -f "$TRAJECTORIES" ] && trajectories=(--trajectories "$TRAJECTORIES")
"$IMAGINENAV" perception evaluate --checkpoint "$MODEL" --test-views "$WORK/views_test" --dataset "$TEST_DATASET" \
  --split "$TEST_SPLIT" --imagined "$IMAGINED" --seed "$SEED" ${trajectories[@]+"${trajectories[@]}"} --out "$REPORT"
